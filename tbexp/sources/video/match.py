"""The template match of ``method="auto"`` (:mod:`.track`): around a predicted point, at a working scale.

The bob's template is matched on a block-averaged copy of a small region of the
full-resolution luma frame (:func:`reduce_block`), by masked normalised cross-correlation
(:func:`~.locate.match_template`); a moving bob's template is smeared along its motion
(its motion blur, :meth:`Matcher.smeared`). :meth:`Matcher.score_at` is the same
correlation at one place only: it confirms a silhouette found near the prediction without
a search; :meth:`Matcher.near` climbs it from the predicted place to the peak (a few places
instead of the whole region). The one-place correlation, the climb and the smear are numba
kernels (:mod:`._match_kernels`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from ._kernels import climb, climb_peak, kernel_terms, masked_correlation, shifts, smear
from .locate import Match, match_template, peak

__all__ = ["BLUR_CACHE", "BLUR_QUANTUM", "BLUR_STEP", "COARSE_MIN_SIDE", "COARSE_PLACES", "EXPLORE_DROP", "Matcher", "match_near", "reduce_block"]

#: Step of the motion-blur length (fraction of the frame-to-frame motion) tried frame to frame.
BLUR_STEP = 0.125
#: A match with the last blur length alone is kept unless its correlation falls by more than
#: this below the previous frame's (``explore=False`` in :func:`match_near`); then the
#: neighbouring lengths are tried too.
EXPLORE_DROP = 0.1
#: The motion blur's vector is taken to this grid (working px) to smear the template: the
#: smeared template and its correlation terms are computed once per grid point and kept
#: (:meth:`Matcher.blurred`; a swing passes the same blur vectors period after period).
BLUR_QUANTUM = 0.5
#: At most this many smeared templates are kept per :class:`Matcher` (the oldest goes first).
BLUR_CACHE = 256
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


_NO_MASK = np.zeros((0, 0), np.float32)


def _terms(template: np.ndarray, mask: np.ndarray | None) -> tuple:
    """The masked correlation's template terms (OpenCV's ``TM_CCOEFF_NORMED`` with a mask): ``a, m, m², Σm, Σm², Σa, var_t`` (:func:`~._match_kernels.kernel_terms`)."""
    return kernel_terms(np.ascontiguousarray(template, np.float32),
                        _NO_MASK if mask is None else np.ascontiguousarray(mask, np.float32))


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
        self._mask = _NO_MASK if mask is None else mask  # the kernels' form: size 0 for none
        self._pad: tuple[np.ndarray, np.ndarray, int] = (template, self._mask, 0)  # see :meth:`_padded`
        self._blurred: dict[tuple[int, int], tuple] = {}  # see :meth:`blurred`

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
        terms = self._terms if blur is None else self.blurred(blur[0] / f, blur[1] / f)[2]
        return float(masked_correlation(patch, *terms))

    def blurred(self, vx: float, vy: float) -> tuple[np.ndarray, np.ndarray | None, tuple]:
        """:meth:`smeared` along ``(vx, vy)`` working px taken to the :data:`BLUR_QUANTUM` grid, and its correlation terms: ``(t, m, terms)``.

        Computed once per grid point and kept (at most :data:`BLUR_CACHE`): a swing passes
        the same blur vectors period after period. A blur vector off the grid by at most
        ``BLUR_QUANTUM / 2`` changes the smeared template by a fraction of a pixel's blur.
        """
        key = (int(round(vx / BLUR_QUANTUM)), int(round(vy / BLUR_QUANTUM)))
        got = self._blurred.get(key)
        if got is None:
            t, m = self.smeared(key[0] * BLUR_QUANTUM, key[1] * BLUR_QUANTUM)
            terms = self._terms if t is self.t else kernel_terms(t, self._mask if m is None else m)
            if len(self._blurred) >= BLUR_CACHE:  # the oldest goes
                del self._blurred[next(iter(self._blurred))]
            got = self._blurred[key] = (t, m, terms)
        return got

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

        The region is reduced once for all lengths; each length's smeared template is
        :meth:`blurred` (kept from earlier frames) and climbed in one compiled call
        (:func:`~._match_kernels.climb_peak`). Returns the match and the fraction that gave it.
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
            t, m, terms = self.blurred(fr * vx / f, fr * vy / f)
            settled, x, y, score, border = climb_peak(roi, ry, rx, th, tw, *terms, res, iy, ix, 4 + int(reach))
            hit = self._working_to_full(ox + x, oy + y, score, border) if settled else self.at(luma, cx, cy, reach, template=t, mask=m)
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

    def _working_to_full(self, x: float, y: float, score: float, on_border: bool) -> tuple:
        """A match at working px ``(x, y)`` as the tracker's ``(x, y, score, on_border)`` in full-resolution px."""
        f = self.f
        return x * f + 0.5 * (f - 1), y * f + 0.5 * (f - 1), float(score), bool(on_border)

    def _full_res(self, m: Match | None, ox: float, oy: float):
        return None if m is None else self._working_to_full(ox + m.x, oy + m.y, m.score, m.on_border)

    def at(self, luma: np.ndarray, cx: float, cy: float, reach: float, *, template=None, mask=None, exclude=()):
        """Best match with the template centre within ``reach`` working px of (cx, cy).

        A large region (a re-detection) is searched coarse to fine (:meth:`_coarse_at`).
        ``exclude``: ``(x, y, radius)`` (full-resolution px) where the template's centre may not
        be (static look-alikes of the bob: a pivot mark).
        """
        template = self.t if template is None else template
        mask = self.mask if template is self.t else mask
        got = self._region(luma, cx, cy, reach)
        if got is None:
            return None
        roi, ox, oy = got
        th, tw = template.shape
        if min(roi.shape[0] - th, roi.shape[1] - tw) >= COARSE_PLACES and th >= 2 * COARSE_MIN_SIDE:
            hit = self._coarse_at(roi, template, mask, self._excluded(exclude, ox, oy, th, tw))
            if hit is not None:
                return self._full_res(hit, ox, oy)
        if not exclude:
            return self._full_res(match_template(roi, template, mask), ox, oy)
        if roi.shape[0] < th or roi.shape[1] < tw:
            return None
        res = cv2.matchTemplate(roi, template, cv2.TM_CCOEFF_NORMED, mask=mask) if mask is not None else \
            cv2.matchTemplate(roi, template, cv2.TM_CCOEFF_NORMED)
        res[~np.isfinite(res)] = -1.0
        for ex, ey, er in self._excluded(exclude, ox, oy, th, tw):
            _blank(res, ex, ey, er)
        return self._full_res(peak(res, th, tw), ox, oy)

    def _excluded(self, exclude, ox: float, oy: float, th: int, tw: int) -> list[tuple[float, float, float]]:
        """``exclude`` (full-resolution px) as places of the correlation map of a region whose origin is ``(ox, oy)`` working px."""
        f = self.f
        return [((x - 0.5 * (f - 1)) / f - ox - 0.5 * (tw - 1), (y - 0.5 * (f - 1)) / f - oy - 0.5 * (th - 1), r / f)
                for x, y, r in exclude]

    def _coarse_at(self, roi: np.ndarray, template: np.ndarray, mask: np.ndarray | None,
                   exclude: Sequence[tuple[float, float, float]] = ()) -> Match | None:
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
        for ex, ey, er in exclude:
            _blank(res2, 0.5 * ex, 0.5 * ey, 0.5 * er + 1.0)
        terms = self._terms if template is self.t else _terms(template, mask)
        res = np.full((roi.shape[0] - th + 1, roi.shape[1] - tw + 1), -2.0, np.float32)
        settled_any = False
        for _ in range(2):  # the two best coarse places, apart by at least half the template
            _, _, _, (x2, y2) = cv2.minMaxLoc(res2)
            iy, ix = min(res.shape[0] - 1, 2 * y2), min(res.shape[1] - 1, 2 * x2)
            settled_any |= bool(climb(roi, 0, 0, th, tw, *terms, res, iy, ix, 8))
            res2[max(0, y2 - half[0] // 2) : y2 + half[0] // 2 + 1, max(0, x2 - half[1] // 2) : x2 + half[1] // 2 + 1] = -2.0
        if not settled_any:
            return None
        for ex, ey, er in exclude:  # a climb that ran onto an excluded place
            _blank(res, ex, ey, er, -2.0)
        return peak(res, th, tw)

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
        res = np.empty((rh - th + 1, rw - tw + 1), np.float32)
        settled, x, y, score, border = climb_peak(roi, ry, rx, th, tw, *terms, res, iy, ix, 4 + int(reach))
        if not settled:
            return self.at(luma, cx, cy, reach, template=template, mask=mask)
        return self._working_to_full(ox + x, oy + y, score, border)


def _blank(res: np.ndarray, x: float, y: float, r: float, value: float = -1.0) -> None:
    """Set the places of a correlation map within ``r`` of ``(x, y)`` (map px) to ``value``."""
    h, w = res.shape
    x0, x1 = max(0, int(math.floor(x - r))), min(w, int(math.ceil(x + r)) + 1)
    y0, y1 = max(0, int(math.floor(y - r))), min(h, int(math.ceil(y + r)) + 1)
    if x1 <= x0 or y1 <= y0:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    sub = res[y0:y1, x0:x1]
    sub[(xx - x) ** 2 + (yy - y) ** 2 <= r * r] = value


def match_near(matcher: Matcher, luma: np.ndarray, hist: list, pred: tuple[float, float, float], reach: float,
               blur_frac: float, explore: bool = True, last_score: float = 1.0,
               offset: tuple[float, float] = (0.0, 0.0)) -> tuple[tuple | None, float]:
    """The match near the prediction; a moving bob's also smeared by its motion blur.

    The blur's length is a fraction of the frame-to-frame motion (the exposure over the
    frame interval: a property of the camera). ``explore``: the lengths one
    :data:`BLUR_STEP` either side of the last one are tried too and the best is kept;
    otherwise the last one alone, and the neighbours too only if its match falls more than
    :data:`EXPLORE_DROP` below ``last_score`` (the previous frame's), or lies on the region's
    border. ``offset``: where the template's match lies from the point ``hist`` and ``pred``
    follow (the silhouette centre, when the track is moved to it): the search is centred
    there.
    """
    px, py, speed = pred
    cx, cy = px + offset[0], py + offset[1]
    if len(hist) >= 2 and hist[-1][0] - hist[-2][0] == 1 and speed > 0.75 * matcher.f:
        vx, vy = px - hist[-1][1], py - hist[-1][2]
        if not explore:
            hit, frac = matcher.at_smeared(luma, cx, cy, reach, vx, vy, (blur_frac,))
            if hit is not None and hit[2] >= last_score - EXPLORE_DROP and not hit[3]:
                return hit, frac
        fracs = tuple(v for v in (blur_frac - BLUR_STEP, blur_frac, blur_frac + BLUR_STEP) if 0 <= v <= 1 + 1e-9)
        return matcher.at_smeared(luma, cx, cy, reach, vx, vy, fracs)
    return matcher.near(luma, cx, cy, reach), blur_frac
