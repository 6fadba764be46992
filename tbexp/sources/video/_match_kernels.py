"""The compiled kernels of the template match (:mod:`.match`): numba, ``cache=True``.

- :func:`correlation_at`: OpenCV's masked ``TM_CCOEFF_NORMED`` at one place (float64 sums);
- :func:`climb`: its hill climb from a place to the peak; :func:`peak_of`, :func:`climb_peak`:
  the peak's sub-pixel place, as :func:`~.locate.peak`;
- :func:`shifts`, :func:`smear`: the template smeared along the motion (exact bilinear
  weights, as ``warpAffine``); :func:`kernel_terms`: the correlation's template terms.

All of them live in this one module: numba's cache does not see a change in a kernel that
another module's kernel calls. Rows are sliced at their offset so that the loops index from
0 (no wraparound checks: vectorised); the sums are reassociated (``fastmath`` reassoc and
contract: the same values to float rounding).
"""

from __future__ import annotations

import numpy as np

from ._switch import jit

__all__ = ["correlation_at", "masked_correlation", "climb", "peak_of", "climb_peak", "shifts", "smear", "kernel_terms"]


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


shifts = jit(_shifts)
smear = jit(_smear, **_FAST)
kernel_terms = jit(_kernel_terms, **_FAST)
