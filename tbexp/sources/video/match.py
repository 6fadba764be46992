"""The template match of ``method="auto"`` (:mod:`.track`): around a predicted point, at a working scale.

The bob's template is matched on a block-averaged copy of a small region of the
full-resolution luma frame (:func:`reduce_block`), by masked normalised cross-correlation
(:func:`~.locate.match_template`); a moving bob's template is smeared along its motion
(its motion blur, :meth:`Matcher.smeared`). :meth:`Matcher.score_at` is the same
correlation at one place only: it confirms a silhouette found near the prediction without
a search; :meth:`Matcher.near` climbs it from the predicted place to the peak (a few places
instead of the whole region). The one-place correlation, the climb and the smear are numba
kernels.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ...signal._jit import jit
from .locate import Match, match_template, peak

__all__ = ["BLUR_STEP", "COARSE_MIN_SIDE", "COARSE_PLACES", "EXPLORE_DROP", "Matcher", "match_near", "reduce_block"]

#: Step of the motion-blur length (fraction of the frame-to-frame motion) tried frame to frame.
BLUR_STEP = 0.125
#: A match with the last blur length alone is kept unless its correlation falls by more than
#: this below the previous frame's (``explore=False`` in :func:`match_near`); then the
#: neighbouring lengths are tried too.
EXPLORE_DROP = 0.1
#: :meth:`Matcher.at` searches coarse to fine where the region has at least this many template
#: places across, and the template at least twice :data:`COARSE_MIN_SIDE` px.
COARSE_PLACES = 24
COARSE_MIN_SIDE = 7


def reduce_block(img: np.ndarray, f: int) -> np.ndarray:
    """Block average by ``f`` (float32)."""
    img = np.asarray(img, np.float32)
    if f == 1:
        return img
    h, w = img.shape
    return cv2.resize(img[: h - h % f, : w - w % f], (w // f, h // f), interpolation=cv2.INTER_AREA)


def _correlation_at(img, y0, x0, th, tw, a, m, m2, sm, sm2, sa, var_t):
    """OpenCV's masked ``TM_CCOEFF_NORMED`` of the ``th × tw`` template at ``img[y0:, x0:]``, from the template terms of :class:`Matcher` (float64 sums).

    ``img`` C-contiguous: each row is read with unit stride (vectorised).
    """
    off = np.float64(img[y0 + th // 2, x0 + tw // 2])  # any offset: the correlation does not see it; this one keeps the sums small
    s_m = s_m2 = s_vm2 = s_a = 0.0
    for y in range(th):
        # slices indexed from 0 by the loop: provably non-negative, so no wraparound checks (vectorised)
        row = img[y0 + y, x0:]
        k0 = y * tw
        mr, m2r, ar = m[k0:], m2[k0:], a[k0:]
        for x in range(tw):
            v = np.float64(row[x]) - off
            s_m += v * mr[x]
            s_vm2 += v * m2r[x]
            s_m2 += v * v * m2r[x]
            s_a += v * ar[x]
    mean = s_m / sm
    var_i = s_m2 - 2.0 * mean * s_vm2 + mean * mean * sm2
    if not var_i > 1e-6 * sm2 or not var_t > 0:
        return -1.0
    return (s_a - mean * sa) / np.sqrt(var_i * var_t)


def _masked_correlation(patch, a, m, m2, sm, sm2, sa, var_t):
    """:func:`_correlation_at` of a whole patch (C-contiguous, the template's size)."""
    return correlation_at(patch, 0, 0, patch.shape[0], patch.shape[1], a, m, m2, sm, sm2, sa, var_t)


#: Reassociated sums (vectorised): the same correlation to float rounding.
_FAST = {"fastmath": {"reassoc", "contract"}}
correlation_at = jit(_correlation_at, **_FAST)
masked_correlation = jit(_masked_correlation, **_FAST)


def _climb(roi, ry, rx, th, tw, a, m, m2, sm, sm2, sa, var_t, res, iy, ix, max_steps):
    """Hill-climb the masked correlation over ``roi`` from template place ``(iy, ix)``: fills ``res`` where evaluated.

    Each step evaluates the 3×3 places around the current one (those not yet in ``res``,
    marked below −1.5) and moves to the best; it stops where the current place is the best
    of its neighbours (returns ``True``) or after ``max_steps`` (``False``). Every place
    evaluated is at most the final one, so ``res``'s maximum is where the climb stopped.
    """
    h, w = res.shape
    for _ in range(max_steps):
        by, bx = iy, ix
        for y in range(max(0, iy - 1), min(h, iy + 2)):
            for x in range(max(0, ix - 1), min(w, ix + 2)):
                if res[y, x] < -1.5:
                    res[y, x] = correlation_at(roi, ry + y, rx + x, th, tw, a, m, m2, sm, sm2, sa, var_t)
                if res[y, x] > res[by, bx]:
                    by, bx = y, x
        if by == iy and bx == ix:
            return True
        iy, ix = by, bx
    return False


climb = jit(_climb, **_FAST)


def _parabola_offset(fm, f0, fp):
    """:func:`~.locate.peak`'s sub-pixel parabola through three samples (float64), clipped to ±0.5."""
    fm, f0, fp = np.float64(fm), np.float64(f0), np.float64(fp)
    den = fm - 2.0 * f0 + fp
    if not den < 0:
        return 0.0
    return min(0.5, max(-0.5, 0.5 * (fm - fp) / den))


def _peak_of(res, th, tw):
    """:func:`~.locate.peak` of a correlation map in one compiled pass: ``(x, y, score, on_border)`` of its first maximum in row order."""
    h, w = res.shape
    best, iy, ix = res[0, 0], 0, 0
    for y in range(h):
        for x in range(w):
            if res[y, x] > best:
                best, iy, ix = res[y, x], y, x
    dx = _parabola_offset(res[iy, ix - 1], res[iy, ix], res[iy, ix + 1]) if 0 < ix < w - 1 else 0.0
    dy = _parabola_offset(res[iy - 1, ix], res[iy, ix], res[iy + 1, ix]) if 0 < iy < h - 1 else 0.0
    border = (ix == 0 or iy == 0 or ix == w - 1 or iy == h - 1) and (w > 1 or h > 1)
    return ix + dx + 0.5 * (tw - 1), iy + dy + 0.5 * (th - 1), np.float64(best), border


def _climb_peak(roi, ry, rx, th, tw, a, m, m2, sm, sm2, sa, var_t, res, iy, ix, max_steps):
    """:func:`_climb` from ``(iy, ix)`` over a fresh ``res``, then :func:`_peak_of`: ``(settled, x, y, score, on_border)``."""
    res[:] = -2.0
    settled = climb(roi, ry, rx, th, tw, a, m, m2, sm, sm2, sa, var_t, res, iy, ix, max_steps)
    x, y, score, border = peak_of(res, th, tw)
    return settled, x, y, score, border


_parabola_offset = jit(_parabola_offset)
peak_of = jit(_peak_of)
climb_peak = jit(_climb_peak, **_FAST)


def _shifts(vx, vy):
    """The template's shifts ``(sx, sy)`` along ``(vx, vy)`` working px: ``−v/2 … +v/2``, one per working px.

    As ``np.linspace(-0.5, 0.5, ceil(|v|) + 1) * float32(v)``, rounded to float32 (the
    shifts as ``warpAffine``'s float32 matrix holds them).
    """
    n = int(np.ceil(np.sqrt(vx * vx + vy * vy))) + 1
    fx, fy = np.float64(np.float32(vx)), np.float64(np.float32(vy))
    sx, sy = np.empty(n), np.empty(n)
    step = 1.0 / (n - 1) if n > 1 else 0.0
    for i in range(n):
        t = 0.5 if i == n - 1 else i * step - 0.5
        sx[i] = np.float64(np.float32(t * fx))
        sy[i] = np.float64(np.float32(t * fy))
    return sx, sy


def _smear(tp, mp, pad, sx, sy, out, mout):
    """The mean of a template and the maximum of its mask, shifted by each ``(sx[i], sy[i])`` (bilinear, exact weights).

    ``tp``, ``mp``: the template with its edges replicated and the mask with zeros, both
    padded by ``pad`` px (more than any shift); ``mp`` of size 0: no mask. A shift's value
    at ``(y, x)`` is the bilinear interpolation at ``(y − sy, x − sx)``, as OpenCV's
    ``warpAffine`` of a translation gives it.
    """
    h, w = out.shape
    out[:] = 0.0
    mout[:] = 0.0
    for i in range(sx.size):
        u, v = -sx[i], -sy[i]
        ix, iy = int(np.floor(u)), int(np.floor(v))
        fx, fy = np.float32(u - ix), np.float32(v - iy)
        w00, w01 = (1 - fx) * (1 - fy), fx * (1 - fy)
        w10, w11 = (1 - fx) * fy, fx * fy
        xa = ix + pad
        for y in range(h):  # rows sliced at the shift: indexed from 0 by the loop (no wraparound checks: vectorised)
            r0, r1 = tp[y + iy + pad, xa:], tp[y + iy + pad + 1, xa:]
            o = out[y]
            for x in range(w):
                o[x] += w00 * r0[x] + w01 * r0[x + 1] + w10 * r1[x] + w11 * r1[x + 1]
        if mp.shape[0]:
            for y in range(h):
                r0, r1 = mp[y + iy + pad, xa:], mp[y + iy + pad + 1, xa:]
                o = mout[y]
                for x in range(w):
                    o[x] = max(o[x], w00 * r0[x] + w01 * r0[x + 1] + w10 * r1[x] + w11 * r1[x + 1])
    out /= np.float32(sx.size)


def _kernel_terms(t, msk):
    """:func:`_terms` of template ``t`` and mask ``msk`` (size 0: none), in one pass (float64 sums)."""
    h, w = t.shape
    n = h * w
    tf = t.ravel()
    m = msk.ravel().copy() if msk.shape[0] > 0 else np.ones(n, np.float32)
    m2 = m * m
    sm = sm2 = smt = 0.0
    for k in range(n):
        sm += m[k]
        sm2 += m2[k]
        smt += m[k] * tf[k]
    mean = np.float32(smt / sm)
    a = np.empty(n, np.float32)
    sa = sat = 0.0
    for k in range(n):
        tc = tf[k] - mean
        a[k] = m2[k] * tc
        sa += a[k]
        sat += a[k] * tc
    return a, m, m2, sm, sm2, sa, sat


def _smeared_climb(roi, ry, rx, tp, mp, pad, vx, vy, iy, ix, max_steps, acc, macc, res):
    """Smear the template along ``(vx, vy)`` (into ``acc``, ``macc``) and climb its correlation over ``roi`` from ``(iy, ix)`` (into ``res``).

    One call for :meth:`Matcher.smeared` + :meth:`Matcher.near`: ``(settled, x, y, score, on_border)`` (:func:`_climb_peak`).
    """
    sx, sy = shifts(vx, vy)
    smear(tp, mp, pad, sx, sy, acc, macc)
    a, m, m2, sm, sm2, sa, var_t = kernel_terms(acc, macc if mp.shape[0] > 0 else mp)
    return climb_peak(roi, ry, rx, acc.shape[0], acc.shape[1], a, m, m2, sm, sm2, sa, var_t, res, iy, ix, max_steps)


shifts = jit(_shifts)
smear = jit(_smear, **_FAST)
kernel_terms = jit(_kernel_terms, **_FAST)
smeared_climb = jit(_smeared_climb, **_FAST)


def _terms(template: np.ndarray, mask: np.ndarray | None) -> tuple:
    """The masked correlation's template terms (OpenCV's ``TM_CCOEFF_NORMED`` with a mask): ``a, m, m², Σm, Σm², Σa, var_t``."""
    m = np.ones_like(template) if mask is None else mask
    m2 = m * m
    sm, sm2 = float(m.sum()), float(m2.sum())
    tc = template - np.float32(float((m * template).sum()) / sm)
    a = m2 * tc
    return a.ravel(), m.ravel(), m2.ravel(), sm, sm2, float(a.sum()), float((a * tc).sum())


class Matcher:
    """Template match around a point of a full-resolution luma frame, at the working scale."""

    def __init__(self, template: np.ndarray, f: int, shape: tuple[int, int], mask: np.ndarray | None = None):
        self.t = template
        self.mask = mask
        self.f = f
        self.h, self.w = shape
        self.half = 0.5 * (template.shape[0] - 1)
        # the masked correlation's template terms, for :meth:`score_at` and :meth:`near`
        self._terms = _terms(template, mask)
        self._mask = np.zeros((0, 0), np.float32) if mask is None else mask  # the kernels' form: size 0 for none
        self._pad: tuple[np.ndarray, np.ndarray, int] = (template, self._mask, 0)  # see :meth:`_padded`

    def score_at(self, luma: np.ndarray, cx: float, cy: float, blur: tuple[float, float] | None = None) -> float | None:
        """The masked correlation of the template placed at the working pixel nearest to (cx, cy) (full-resolution px).

        ``blur``: the template smeared along this motion (full-resolution px, :meth:`smeared`),
        the bob's motion blur. ``None`` if the template would reach past the frame.
        """
        f, side = self.f, self.t.shape[0]
        ix = int(round((cx - 0.5 * (f - 1)) / f - self.half))
        iy = int(round((cy - 0.5 * (f - 1)) / f - self.half))
        if ix < 0 or iy < 0 or (ix + side) * f > self.w or (iy + side) * f > self.h:
            return None
        patch = luma[iy * f : (iy + side) * f, ix * f : (ix + side) * f]
        if f > 1:
            patch = cv2.resize(patch, (side, side), interpolation=cv2.INTER_AREA)
        terms = self._terms
        if blur is not None:
            t, m = self.smeared(blur[0] / f, blur[1] / f)
            if t is not self.t:
                terms = kernel_terms(t, self._mask if m is None else m)
        return float(masked_correlation(patch, *terms))

    def smeared(self, vx: float, vy: float) -> tuple[np.ndarray, np.ndarray | None]:
        """The template (and mask) smeared along ``(vx, vy)`` working px: the bob's motion blur.

        The average of the template shifted over ``−v/2 … +v/2`` (one shift per working px):
        symmetric about the centre, so a blurred bob is matched at its mid-exposure place.
        """
        if math.hypot(vx, vy) < 0.75:
            return self.t, self.mask
        sx, sy = shifts(vx, vy)
        acc, macc = np.empty_like(self.t), np.empty_like(self.t)
        smear(*self._padded(vx, vy), sx, sy, acc, macc)
        return acc, None if self.mask is None else macc

    def _padded(self, vx: float, vy: float) -> tuple[np.ndarray, np.ndarray, int]:
        """The template (edges replicated) and mask (zeros) padded for shifts up to ``±v/2``: ``(tp, mp, pad)``, kept for the next frames."""
        need = int(math.ceil(0.5 * max(abs(vx), abs(vy)))) + 2
        if need > self._pad[2]:
            pad = max(need, 2 * self._pad[2])
            tp = cv2.copyMakeBorder(self.t, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
            mp = self._mask if self.mask is None else cv2.copyMakeBorder(self.mask, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
            self._pad = (tp, mp, pad)
        return self._pad

    def at_smeared(self, luma: np.ndarray, cx: float, cy: float, reach: float, vx: float, vy: float,
                   fractions: tuple[float, ...]):
        """Best of :meth:`near` over motion-blur lengths ``fraction × v`` (v in full-resolution px/frame).

        The region is reduced once for all lengths; each is smeared and climbed in one
        compiled call (:func:`_smeared_climb`). Returns the match and the fraction that gave it.
        """
        best, best_frac = None, 0.0
        got = self._climb_region(luma, cx, cy, reach)
        if got is None:
            return best, best_frac
        roi, ry, rx, rh, rw, ox, oy, iy, ix = got
        th, tw = self.t.shape
        f = self.f
        res = np.empty((rh - th + 1, rw - tw + 1), np.float32)
        for fr in fractions:
            wx, wy = fr * vx / f, fr * vy / f
            if math.hypot(wx, wy) < 0.75:
                t, m = self.t, self.mask
                settled, x, y, score, border = climb_peak(roi, ry, rx, th, tw, *self._terms, res, iy, ix, 4 + int(reach))
            else:
                t, macc = np.empty_like(self.t), np.empty_like(self.t)
                settled, x, y, score, border = smeared_climb(roi, ry, rx, *self._padded(wx, wy), wx, wy, iy, ix, 4 + int(reach), t, macc, res)
                m = None if self.mask is None else macc
            if settled:
                hit = (ox + x) * f + 0.5 * (f - 1), (oy + y) * f + 0.5 * (f - 1), score, bool(border)
            else:
                hit = self.at(luma, cx, cy, reach, template=t, mask=m)
            if hit is not None and (best is None or hit[2] > best[2]):
                best, best_frac = hit, fr
        return best, best_frac

    def _region(self, luma: np.ndarray, cx: float, cy: float, reach: float):
        """The reduced search region for template centres within ``reach`` working px of (cx, cy), and its origin (working px)."""
        f = self.f
        r = (self.half + reach + 1.0) * f
        x0, x1 = int(math.floor((cx - r) / f)) * f, int(math.ceil((cx + r) / f)) * f
        y0, y1 = int(math.floor((cy - r) / f)) * f, int(math.ceil((cy + r) / f)) * f
        wf, hf = self.w - self.w % f, self.h - self.h % f
        cx0, cx1, cy0, cy1 = max(0, x0), min(wf, x1), max(0, y0), min(hf, y1)
        if cx1 - cx0 < f or cy1 - cy0 < f:
            return None
        roi = reduce_block(luma[cy0:cy1, cx0:cx1], f)
        pl, pr, pt, pb = (cx0 - x0) // f, (x1 - cx1) // f, (cy0 - y0) // f, (y1 - cy1) // f
        if pl or pr or pt or pb:  # the region reaches past the frame: pad (a bob half in view is still found)
            cap = self.t.shape[0] - 1
            roi = cv2.copyMakeBorder(roi, min(pt, cap), min(pb, cap), min(pl, cap), min(pr, cap), cv2.BORDER_REPLICATE)
            pl, pt = min(pl, cap), min(pt, cap)
        return roi, cx0 / f - pl, cy0 / f - pt

    def _full_res(self, m: Match | None, ox: float, oy: float):
        if m is None:
            return None
        f = self.f
        return (ox + m.x) * f + 0.5 * (f - 1), (oy + m.y) * f + 0.5 * (f - 1), m.score, m.on_border

    def at(self, luma: np.ndarray, cx: float, cy: float, reach: float, *, template=None, mask=None):
        """Best match with the template centre within ``reach`` working px of (cx, cy).

        A large region (a re-detection) is searched coarse to fine (:meth:`_coarse_at`).
        """
        template = self.t if template is None else template
        mask = self.mask if template is self.t else mask
        got = self._region(luma, cx, cy, reach)
        if got is None:
            return None
        roi, ox, oy = got
        th, tw = template.shape
        if min(roi.shape[0] - th, roi.shape[1] - tw) >= COARSE_PLACES and th >= 2 * COARSE_MIN_SIDE:
            hit = self._coarse_at(roi, template, mask)
            if hit is not None:
                return self._full_res(hit, ox, oy)
        return self._full_res(match_template(roi, template, mask), ox, oy)

    def _coarse_at(self, roi: np.ndarray, template: np.ndarray, mask: np.ndarray | None) -> Match | None:
        """The best match over ``roi``, coarse to fine: the whole region at half the working scale, then a climb at full scale from each of the two best coarse places.

        OpenCV's masked correlation over a whole frame costs milliseconds; the plain one at half
        the scale a small part of that. The climbs use the mask. ``None`` (the caller searches the whole region at full scale) if no
        climb settles.
        """
        th, tw = template.shape
        half = (th // 2, tw // 2)
        r2 = cv2.resize(roi[: roi.shape[0] // 2 * 2, : roi.shape[1] // 2 * 2], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        t2 = cv2.resize(template[: half[0] * 2, : half[1] * 2], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
        # the coarse places by the plain correlation (OpenCV's masked one costs several times more
        # over a whole frame); the mask counts in the climbs that follow
        res2 = cv2.matchTemplate(r2, t2, cv2.TM_CCOEFF_NORMED)
        res2[~np.isfinite(res2)] = -1.0
        terms = self._terms if template is self.t else _terms(template, mask)
        res = np.full((roi.shape[0] - th + 1, roi.shape[1] - tw + 1), -2.0, np.float32)
        settled_any = False
        for _ in range(2):  # the two best coarse places, apart by at least half the template
            _, _, _, (x2, y2) = cv2.minMaxLoc(res2)
            iy, ix = min(res.shape[0] - 1, 2 * y2), min(res.shape[1] - 1, 2 * x2)
            settled_any |= bool(climb(roi, 0, 0, th, tw, *terms, res, iy, ix, 8))
            res2[max(0, y2 - half[0] // 2) : y2 + half[0] // 2 + 1, max(0, x2 - half[1] // 2) : x2 + half[1] // 2 + 1] = -2.0
        return peak(res, th, tw) if settled_any else None

    def _climb_region(self, luma: np.ndarray, cx: float, cy: float, reach: float):
        """The search region of :meth:`_region` and the template place nearest to (cx, cy) in it, where a climb starts; ``None`` if too small.

        Returns ``(img, ry, rx, rh, rw, ox, oy, iy, ix)``: the region is ``img[ry:ry + rh,
        rx:rx + rw]`` (the frame itself at the working scale 1, where the region lies inside
        it: no copy; else the reduced copy, ``ry = rx = 0``), its origin ``(ox, oy)`` in
        working px.
        """
        th, tw = self.t.shape
        if self.f == 1 and luma.flags.c_contiguous:
            r = self.half + reach + 1.0
            x0, x1, y0, y1 = int(math.floor(cx - r)), int(math.ceil(cx + r)), int(math.floor(cy - r)), int(math.ceil(cy + r))
            if x0 >= 0 and y0 >= 0 and x1 <= self.w and y1 <= self.h:
                if y1 - y0 < th or x1 - x0 < tw:
                    return None
                iy = min(y1 - y0 - th, max(0, int(round(cy - y0 - self.half))))
                ix = min(x1 - x0 - tw, max(0, int(round(cx - x0 - self.half))))
                return luma, y0, x0, y1 - y0, x1 - x0, float(x0), float(y0), iy, ix
        got = self._region(luma, cx, cy, reach)
        if got is None:
            return None
        roi, ox, oy = got
        if roi.shape[0] < th or roi.shape[1] < tw:
            return None
        iy = min(roi.shape[0] - th, max(0, int(round((cy - 0.5 * (self.f - 1)) / self.f - oy - self.half))))
        ix = min(roi.shape[1] - tw, max(0, int(round((cx - 0.5 * (self.f - 1)) / self.f - ox - self.half))))
        return roi, 0, 0, roi.shape[0], roi.shape[1], ox, oy, iy, ix

    def near(self, luma: np.ndarray, cx: float, cy: float, reach: float, *, template=None, mask=None):
        """:meth:`at` found by climbing the correlation from (cx, cy) (a few places of the region instead of all).

        The same match as :meth:`at` where the correlation has one peak in the region (a bob
        near its predicted place); :meth:`at` itself where the climb does not settle.
        """
        if template is None:
            template, terms = self.t, self._terms
        else:
            terms = _terms(template, mask)
        got = self._climb_region(luma, cx, cy, reach)
        if got is None:
            return None
        roi, ry, rx, rh, rw, ox, oy, iy, ix = got
        th, tw = template.shape
        res = np.full((rh - th + 1, rw - tw + 1), -2.0, np.float32)
        if not climb(roi, ry, rx, th, tw, *terms, res, iy, ix, 4 + int(reach)):
            return self.at(luma, cx, cy, reach, template=template, mask=mask)
        return self._full_res(peak(res, th, tw), ox, oy)


def match_near(matcher: Matcher, luma: np.ndarray, hist: list, pred: tuple[float, float, float], reach: float,
               blur_frac: float, explore: bool = True, last_score: float = 1.0) -> tuple[tuple | None, float]:
    """The match near the prediction; a moving bob's also smeared by its motion blur.

    The blur's length is a fraction of the frame-to-frame motion (the exposure over the
    frame interval: a property of the camera). ``explore``: the lengths one
    :data:`BLUR_STEP` either side of the last one are tried too and the best is kept;
    otherwise the last one alone, and the neighbours too only if its match falls more than
    :data:`EXPLORE_DROP` below ``last_score`` (the previous frame's), or lies on the region's
    border.
    """
    px, py, speed = pred
    if len(hist) >= 2 and hist[-1][0] - hist[-2][0] == 1 and speed > 0.75 * matcher.f:
        vx, vy = px - hist[-1][1], py - hist[-1][2]
        if not explore:
            hit, frac = matcher.at_smeared(luma, px, py, reach, vx, vy, (blur_frac,))
            if hit is not None and hit[2] >= last_score - EXPLORE_DROP and not hit[3]:
                return hit, frac
        fracs = tuple(v for v in (blur_frac - BLUR_STEP, blur_frac, blur_frac + BLUR_STEP) if 0 <= v <= 1 + 1e-9)
        return matcher.at_smeared(luma, px, py, reach, vx, vy, fracs)
    return matcher.near(luma, px, py, reach), blur_frac
