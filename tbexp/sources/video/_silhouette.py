"""The per-pixel arithmetic of :func:`~.locate.silhouette_centre` in two compiled passes (numba).

On the bob's small window (≤ ~160 px square) the cost of the silhouette centre is the
fixed overhead of many small NumPy calls, not the pixels. Two kernels replace them:
:func:`soft_levels` (the levels as order statistics, the soft darkness weights, the dark
pixels written into a padded mask ready for the outside flood) and :func:`moments` (the
weights of the silhouette's outline and inside, its bounding box, centroid and longest
chords). The connected-component floods and the morphology stay with OpenCV (vectorised).
The tests compare the result with the former NumPy/OpenCV implementation to 1e-4 px
(``tests/test_video_silhouette_kernel.py``). Compiled once per machine (``cache=True``,
:func:`tbexp.signal._jit.jit`).
"""

from __future__ import annotations

import numpy as np

from ...signal._jit import jit

__all__ = ["soft_levels", "moments", "select"]


def _select(a, k, lo, hi):
    """Reorder ``a[lo:hi + 1]`` in place so that ``a[k]`` is its k-th smallest value (as ``np.partition``); returns it.

    Quickselect (Hoare partition, the median of three as the pivot): linear time, where
    numba's ``np.sort`` of a few thousand values costs tens of µs.
    """
    while hi > lo:
        mid = (lo + hi) // 2
        if a[mid] < a[lo]:
            a[mid], a[lo] = a[lo], a[mid]
        if a[hi] < a[lo]:
            a[hi], a[lo] = a[lo], a[hi]
        if a[hi] < a[mid]:
            a[hi], a[mid] = a[mid], a[hi]
        pivot = a[mid]
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return a[k]
    return a[k]


def _soft_levels(win, dark):
    """``(ok, hi, scale, outside, box)``: the bright level, ``1 / (hi − lo)``, a mask padded by one pixel, 1 where not darker than half-way, and the bounding box ``(y0, y1, x0, x1)`` (inclusive; ``y1 < 0``: none) of the darker pixels.

    A pixel's darkness weight is ``clip((hi − I) · scale, 0, 1)`` (float32).
    """
    h, w = win.shape
    if h * w > 2500:  # the levels from a ninth of a large window
        flat = win[::3, ::3].copy().ravel()
    else:
        flat = win.copy().ravel()
    n = flat.size
    k_lo, k_hi = int(0.03 * (n - 1)), int(0.8 * (n - 1))
    if not dark:  # a bright bob: the same with the levels mirrored
        k_lo, k_hi = n - 1 - k_lo, n - 1 - k_hi
    k1, k2 = min(k_lo, k_hi), max(k_lo, k_hi)
    v2 = _select(flat, k2, 0, n - 1)
    v1 = _select(flat, k1, 0, k2) if k1 < k2 else v2
    hi, lo = (v2, v1) if k_hi == k2 else (v1, v2)
    outside = np.ones((h + 2, w + 2), np.uint8)
    if not abs(np.float64(hi) - np.float64(lo)) > 4.0:
        return False, 0.0, 0.0, outside, (h, -1, w, -1)
    scale = np.float32(1.0 / (np.float64(hi) - np.float64(lo)))
    half = np.float32(0.5)
    dark_col = np.zeros(w, np.uint8)
    dark_row = np.zeros(h, np.uint8)
    for y in range(h):  # branch-free: numba vectorises it
        acc = np.uint8(0)
        for x in range(w):
            out = np.uint8((hi - win[y, x]) * scale <= half)
            outside[y + 1, x + 1] = out
            dark_col[x] |= 1 - out
            acc |= 1 - out
        dark_row[y] = acc
    y0, y1, x0, x1 = h, -1, w, -1
    for y in range(h):
        if dark_row[y]:
            y0, y1 = min(y0, y), y
    for x in range(w):
        if dark_col[x]:
            x0, x1 = min(x0, x), x
    return True, np.float64(hi), np.float64(scale), outside, (y0, y1, x0, x1)


def _top3_mean(v):
    if v.size < 3:
        return v.max()
    a = b = c = -np.inf
    for t in v:
        if t > a:
            a, b, c = t, a, b
        elif t > b:
            b, c = t, b
        elif t > c:
            c = t
    return (a + b + c) / 3.0


def _moments(win, y0, x0, hi, scale, flooded, filled, ring, inner, box):
    """``(x, y, area, left, right, top, bottom, half_x, half_y)`` of the silhouette ``filled``: its centroid, its bounding box (inclusive), half its longest chords.

    ``win[y0:, x0:]``: the window where ``filled`` etc. start; ``hi, scale``: the levels of :func:`soft_levels`; ``flooded``: its padded mask after the
    outside flood (0: darker than half-way); ``box``: ``(x, y, w, h)`` holding all of
    ``ring``. A pixel weighs 1 inside (``inner``), its darkness on the outline (``ring``)
    unless it is darker than half-way outside the silhouette (a string cut off by the
    opening), else 0.
    """
    h, w = filled.shape
    hi32, scale32 = np.float32(hi), np.float32(scale)
    zero, one = np.float32(0.0), np.float32(1.0)
    col = np.zeros(w)
    row = np.zeros(h)
    bx0, bx1, by0, by1 = w, -1, h, -1
    for y in range(box[1], box[1] + box[3]):
        for x in range(box[0], box[0] + box[2]):
            f = filled[y, x]
            if f:
                bx0, bx1, by0, by1 = min(bx0, x), max(bx1, x), min(by0, y), max(by1, y)
            if inner[y, x]:
                v = 1.0
            elif ring[y, x] and (f or flooded[y + 1, x + 1] != 0):
                v = np.float64(min(max((hi32 - win[y + y0, x + x0]) * scale32, zero), one))
            else:
                continue
            col[x] += v
            row[y] += v
    s = col.sum()
    sx = 0.0
    for x in range(w):
        sx += col[x] * x
    sy = 0.0
    for y in range(h):
        sy += row[y] * y
    return (sx / s, sy / s, s, bx0, bx1, by0, by1,
            0.5 * _top3_mean(row), 0.5 * _top3_mean(col))


_top3_mean = jit(_top3_mean)
select = _select = jit(_select)
soft_levels = jit(_soft_levels)
moments = jit(_moments)
