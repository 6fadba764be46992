"""The silhouette centre of :func:`~.locate.silhouette_centre` in one compiled pass (numba).

On the bob's small window (≤ ~160 px square) the cost of the silhouette centre was the
fixed overhead of many small library calls, not the pixels. :func:`silhouette` does all of
it in one call, reading the window in place in its frame: the levels as order statistics
(a histogram for uint8 windows, else :func:`select`), the pixels darker than half-way
(for uint8 an integer range equal to the float threshold, :func:`_bright_range`) and their
bounding box, then on the crop around them (flat images with a margin, :mod:`._binary`)
the holes filled, the opening, the component nearest to the centre (8-connected), its
outline and inside, and the moments (weights of the outline and inside, bounding box,
centroid, longest chords). The crop's rows (~60 px) are too short for the compiler's
vector loops: the per-pixel steps run as one loop over the flat crop. The binary steps
give the pixels of OpenCV's (``cv2.floodFill``, ``cv2.morphologyEx`` with ``MORPH_OPEN``,
``cv2.dilate``, ``cv2.erode`` with ``BORDER_REPLICATE``, ``cv2.boundingRect``); the tests
compare the result with the former OpenCV implementation to 1e-6 px
(``tests/test_video_silhouette_fused.py``) and with the NumPy one before it to 1e-4 px
(``tests/test_video_silhouette_kernel.py``). Compiled once per machine (``cache=True``,
:func:`tbexp.signal._jit.jit`).
"""

from __future__ import annotations

import hashlib

import numpy as np

from . import _binary
from ._binary import (
    SQUARE3,
    component8,
    fill_holes_flat,
    flood_flat,
    frame,
    morph_flat,
    morph_into,
    nearest,
    row_extents,
)
from ._switch import jit

__all__ = ["silhouette", "select", "frame", "flood_flat", "morph_flat"]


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


def _levels(img, wy0, wx0, h, w, dark, counts):
    """``(ok, hi, lo)``: the bright level (80th percentile) and the bob's (3rd) of the ``h × w`` window of ``img`` at ``(wy0, wx0)``, float32; ``ok``: more than 4 apart.

    ``counts``: ``img`` holds integers 0…255 (uint8), whose order statistics come from
    their histogram (four interleaved ones: a wall of one grey level would otherwise
    increment one count after the other), else from :func:`select`.
    """
    step = 3 if h * w > 2500 else 1  # the levels from a ninth of a large window
    nx = (w + step - 1) // step
    n = ((h + step - 1) // step) * nx
    k_lo, k_hi = int(0.03 * (n - 1)), int(0.8 * (n - 1))
    if not dark:  # a bright bob: the same with the levels mirrored
        k_lo, k_hi = n - 1 - k_lo, n - 1 - k_hi
    k1, k2 = min(k_lo, k_hi), max(k_lo, k_hi)
    if counts:
        hist4 = np.zeros((4, 256), np.int64)
        for y in range(0, h, step):
            r = img[wy0 + y, wx0 : wx0 + w]
            for j in range(nx):
                hist4[j & 3, np.int64(r[j * step])] += 1
        hist = hist4[0] + hist4[1] + hist4[2] + hist4[3]
        v1, v2 = _kth(hist, k1), _kth(hist, k2)
    else:
        flat = np.empty(n, img.dtype)
        i = 0
        for y in range(0, h, step):
            r = img[wy0 + y, wx0 : wx0 + w]
            for x in range(0, w, step):
                flat[i] = r[x]
                i += 1
        v2 = np.float32(_select(flat, k2, 0, n - 1))
        v1 = np.float32(_select(flat, k1, 0, k2)) if k1 < k2 else v2
    hi, lo = (v2, v1) if k_hi == k2 else (v1, v2)
    return abs(np.float64(hi) - np.float64(lo)) > 4.0, hi, lo


def _kth(hist, k):
    """The ``k``-th smallest value (float32) of the values counted in ``hist``."""
    c = 0
    for v in range(hist.size):
        c += hist[v]
        if c > k:
            return np.float32(v)
    return np.float32(hist.size - 1)


def _not_dark(v, hi, scale):
    """``v`` is not darker than half-way: ``(hi - v) · scale ≤ ½`` in float32 (the weight's formula)."""
    return (hi - np.float32(v)) * scale <= np.float32(0.5)


def _bright_range(hi, scale):
    """``(a, b)``: the uint8 values ``v`` not darker than half-way (:func:`_not_dark`) are ``a ≤ v ≤ b`` (``(1, 0)``: none).

    The float32 weight ``(hi - v) · scale`` is monotonic in ``v`` (each rounding is), so
    they are those from (``scale > 0``, a dark bob) or up to (a bright bob) one value, found
    by bisection: an integer comparison per pixel then gives the float formula's result.
    """
    up = scale > 0
    if not _not_dark(255 if up else 0, hi, scale):
        return np.uint8(1), np.uint8(0)
    a, b = 0, 255
    if up:  # bisect for the first value not dark
        while a < b:
            m = (a + b) // 2
            if _not_dark(m, hi, scale):
                b = m
            else:
                a = m + 1
        return np.uint8(a), np.uint8(255)
    while a < b:  # for the last one
        m = (a + b + 1) // 2
        if _not_dark(m, hi, scale):
            a = m
        else:
            b = m - 1
    return np.uint8(0), np.uint8(a)


def _dark_box(img, wy0, wx0, h, w, hi, scale, counts, va, vb):
    """``(y0, y1, x0, x1)``, inclusive (``y1 < 0``: none): the bounding box of the pixels darker than half-way in the ``h × w`` window of ``img`` at ``(wy0, wx0)``.

    ``counts``: ``img`` is uint8, its pixels not darker than half-way those in ``va…vb`` (:func:`_bright_range`).
    """
    dark_col = np.zeros(w, np.uint8)
    dark_row = np.zeros(h, np.uint8)
    for y in range(h):  # branch-free: numba vectorises it
        acc = np.uint8(0)
        r = img[wy0 + y, wx0 : wx0 + w]
        if counts:
            for x in range(w):
                d = np.uint8(1) - (np.uint8(r[x] >= va) & np.uint8(r[x] <= vb))
                dark_col[x] |= d
                acc |= d
        else:
            for x in range(w):
                d = np.uint8(1) - np.uint8(_not_dark(r[x], hi, scale))
                dark_col[x] |= d
                acc |= d
        dark_row[y] = acc
    y0, y1 = _first_last(dark_row)
    x0, x1 = _first_last(dark_col)
    return y0, y1, x0, x1


def _first_last(flags):
    """The first and the last index where ``flags`` is set (``len(flags), -1`` if none)."""
    first, last = flags.size, -1
    for i in range(flags.size):
        if flags[i]:
            first, last = min(first, i), i
    return first, last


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


def _moments(vals, hi, scale, outside, filled, outline, inner, h, w, r):
    """``(x, y, area, half_x, half_y)`` of the silhouette ``filled``: its centroid, area and half its longest chords.

    ``vals``: the pixels, ``filled`` etc. the silhouette's flat images (``h × w``, margin
    ``r``; in the image's rows the margins may hold anything); ``hi, scale``: the levels;
    ``outside``: 0 where darker than half-way, else 1. A pixel weighs 1 inside
    (``inner``), its darkness on the outline (``outline``) unless it is darker than
    half-way outside the silhouette (a string cut off by the opening), else 0.
    """
    p = w + 2 * r
    a, b = r * p, (r + h) * p  # the image's rows
    zero, one = np.float32(0.0), np.float32(1.0)
    v = np.empty(b - a, np.float32)  # the weights (float32 values: their sums in float64 are exact for uint8 windows)
    vv, o, f, g, i = vals[a:b], outside[a:b], filled[a:b], outline[a:b], inner[a:b]  # indices from 0: no wraparound checks
    for k in range(b - a):  # one long branch-free loop: numba vectorises it
        soft = min(max((hi - np.float32(vv[k])) * scale, zero), one)
        # 1 inside, else the darkness where it counts (0 ≤ soft ≤ 1: the same values as a branch)
        v[k] = max(soft * np.float32(g[k] & (f[k] | o[k])), np.float32(i[k]))
    col = np.zeros(w)
    row = np.zeros(h)
    for y in range(h):
        vr = v[y * p + r : y * p + r + w]
        row[y] = _sum(vr)
        for x in range(w):
            col[x] += vr[x]
    s = _sum(col)
    sx = 0.0
    for x in range(w):
        sx += col[x] * x
    sy = 0.0
    for y in range(h):
        sy += row[y] * y
    return sx / s, sy / s, s, 0.5 * _top3_mean(row), 0.5 * _top3_mean(col)


def _sum(v):
    """``v.sum()`` in four interleaved partial sums (a quarter of the sequential latency)."""
    a0 = a1 = a2 = a3 = 0.0
    n = v.size - v.size % 4
    for k in range(0, n, 4):
        a0 += v[k]
        a1 += v[k + 1]
        a2 += v[k + 2]
        a3 += v[k + 3]
    for k in range(n, v.size):
        a0 += v[k]
    return (a0 + a1) + (a2 + a3)


def _kernel(binary_stamp: int):
    """:func:`_silhouette` as a closure over ``binary_stamp``, the hash of :mod:`._binary`'s source.

    numba renews a cached function when its own file changes, not when a function it calls
    in another file does; the key of its cache holds the values of the closure's
    variables, so a changed :mod:`._binary` compiles the kernel anew.
    """

    def _silhouette(img, wy0, wy1, wx0, wx1, dark, counts, open_el, ring_el, margin):
        """``(found, x, y, area, left, right, top, bottom, half_x, half_y)``: the silhouette centre of the window ``img[wy0:wy1, wx0:wx1]`` (see :func:`~.locate.silhouette_centre`), in the window's coordinates.

        ``open_el``: the opening's structuring element (1×1: none); ``ring_el``: that of the
        outline's dilation; ``margin``: the border (px) kept around the darker pixels' bounding
        box, where all the binary steps run (zeros outside it: the same result on fewer pixels).
        ``img`` (2-D, C-contiguous: the window is read in place, its rows contiguous) is float32
        or uint8 (its values taken as float32; ``counts``: it is uint8).
        """
        binary_stamp  # noqa: B018 - numba's cache key holds the closure's variables
        h, w = wy1 - wy0, wx1 - wx0
        none = (False, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0.0, 0.0)
        ok, hi, lo = _levels(img, wy0, wx0, h, w, dark, counts)
        if not ok:
            return none
        scale = np.float32(1.0 / (np.float64(hi) - np.float64(lo)))
        va, vb = _bright_range(hi, scale) if counts else (np.uint8(1), np.uint8(0))
        y0, y1, x0, x1 = _dark_box(img, wy0, wx0, h, w, hi, scale, counts, va, vb)
        if y1 < 0:
            return none
        y0, y1, x0, x1 = max(0, y0 - margin), min(h, y1 + margin + 1), max(0, x0 - margin), min(w, x1 + margin + 1)
        ch, cw = y1 - y0, x1 - x0
        # the binary steps on flat images with a margin r: at least each element's reach plus one
        r = max(open_el.shape[0], open_el.shape[1], ring_el.shape[0], ring_el.shape[1], 3) // 2 + 1
        p, n = cw + 2 * r, (ch + 2 * r) * (cw + 2 * r)
        outside = np.empty(n, np.uint8)  # 1: not darker than half-way (the margin undefined)
        core = np.empty(n, np.uint8)  # 1: darker
        spare, buf = np.empty(n, np.uint8), np.empty(n, np.uint8)  # the opening's eroded image, later the inside; the morphology's buffer
        first, last, count = np.empty(ch, np.int64), np.empty(ch, np.int64), np.empty(ch, np.int64)
        vals = np.empty(n, img.dtype)  # the crop's pixels, flat (the margin undefined)
        for y in range(ch):
            k = (y + r) * p + r
            vr, wr = vals[k : k + cw], img[wy0 + y0 + y, wx0 + x0 : wx0 + x1]
            for x in range(cw):
                vr[x] = wr[x]
        a, b = r * p, (r + ch) * p  # the image's rows: one long loop (numba vectorises it), where one per row is too short
        vv, oo, cc = vals[a:b], outside[a:b], core[a:b]  # indices from 0: no wraparound checks
        if counts:
            for k in range(b - a):
                out = np.uint8(vv[k] >= va) & np.uint8(vv[k] <= vb)
                oo[k] = out
                cc[k] = out ^ np.uint8(1)
        else:
            for k in range(b - a):
                out = np.uint8(_not_dark(vv[k], hi, scale))
                oo[k] = out
                cc[k] = out ^ np.uint8(1)
        row_extents(core, ch, cw, r, first, last, count)
        # holes filled (a highlight, also one near the outline): all not reached from the border
        fill_holes_flat(core, ch, cw, r, first, last, count)
        if open_el.size > 1:
            frame(core, ch, cw, r, 1, 1)
            morph_into(core, spare, ch, r, p, open_el, True, buf)
            frame(spare, ch, cw, r, 0, 0)
            morph_into(spare, core, ch, r, p, open_el, False, buf)
        frame(core, ch, cw, r, 0, 0)
        cy, cx = h // 2 - y0, w // 2 - x0
        # the component nearest to the window's centre: that of the silhouette pixel nearest to it
        if not (0 <= cy < ch and 0 <= cx < cw and core[(cy + r) * p + cx + r]):
            cy, cx = nearest(core, ch, cw, r, cy, cx)
            if cy < 0:
                return none
        filled = np.empty(n, np.uint8)
        by0, by1, bx0, bx1 = component8(core, ch, cw, r, cy, cx, filled)
        outline = np.empty(n, np.uint8)
        morph_into(filled, outline, ch, r, p, ring_el, False, buf)
        frame(filled, ch, cw, r, 1, 1)
        inner = spare
        morph_into(filled, inner, ch, r, p, SQUARE3, True, buf)
        x, y, s, ex, ey = _moments(vals, hi, scale, outside, filled, outline, inner, ch, cw, r)
        return True, x + x0, y + y0, s, bx0 + x0, bx1 + x0, by0 + y0, by1 + y0, ex, ey

    return _silhouette


def _source_stamp(module) -> int:
    """A hash of ``module``'s source file (0 if it cannot be read)."""
    try:
        with open(module.__file__, "rb") as f:
            return int(hashlib.sha256(f.read()).hexdigest()[:15], 16)
    except (OSError, TypeError):  # pragma: no cover - no source file
        return 0


_top3_mean = jit(_top3_mean)
_first_last = jit(_first_last)
select = _select = jit(_select)
_kth = jit(_kth)
_levels = jit(_levels)
_not_dark = jit(_not_dark)
_bright_range = jit(_bright_range)
_dark_box = jit(_dark_box)
_sum = jit(_sum)
_moments = jit(_moments)
silhouette = jit(_kernel(_source_stamp(_binary)))
