"""Binary image steps of the silhouette kernel on a flat, padded layout (numba).

An ``h × w`` image lies in a flat uint8 array of ``(h + 2r) × (w + 2r)`` pixels, row
stride ``p = w + 2r``: pixel ``(y, x)`` at ``(y + r) · p + x + r``, a margin of ``r`` pixels
around it. The margin holds the value the next step needs outside the image (1 before
an erosion, 0 before a dilation or a flood), its outermost ring a sentinel that stops a
flood without bounds checks. Each point of a structuring element is then one long loop
over the whole image (vectorised by the compiler), where a 2-D image would need one
short loop per row.

:func:`flood` and :func:`morph` give the 2-D results of ``cv2.floodFill`` and
``cv2.erode``/``cv2.dilate`` (default border) through this layout; the tests compare them
pixel for pixel (``tests/test_video_silhouette_fused.py``).
"""

from __future__ import annotations

import numpy as np

from ...signal._jit import jit

__all__ = ["frame", "ring", "flood_flat", "morph_flat", "flood", "morph"]


def _frame(a, h, w, r, value, sentinel):
    """Set the margin of the flat image ``a`` (``h × w``, margin ``r``) to ``value``, its outermost ring to ``sentinel``."""
    p, q = w + 2 * r, h + 2 * r
    a[: r * p] = value
    a[(r + h) * p :] = value
    for y in range(r - 1, r + h):  # a row's right margin and the next one's left margin
        a[y * p + r + w : (y + 1) * p + r] = value
    a[:p] = sentinel
    a[(q - 1) * p :] = sentinel
    for y in range(q):
        a[y * p] = sentinel
        a[y * p + p - 1] = sentinel


def _ring(a, h, w, r, value):
    """Set the ring of pixels just around the flat image ``a`` (``h × w``, margin ``r ≥ 2``) to ``value``."""
    p = w + 2 * r
    for x in range(r - 1, r + w + 1):
        a[(r - 1) * p + x] = value
        a[(r + h) * p + x] = value
    for y in range(r, r + h):
        a[y * p + r - 1] = value
        a[y * p + r + w] = value


def _flood_flat(a, k, p, conn8, new):
    """``cv2.floodFill`` of the flat image ``a`` (row stride ``p``, in place) from pixel ``k`` with ``new``.

    Fills the pixels equal to the seed's, 4- or 8-connected, up to the sentinel ring
    (which must differ from the seed's value, as must ``new``). A scan-line fill: each
    popped seed fills its row's run and pushes the start of each run of the seed's value
    in the rows above and below (touching it: 8-connected, also diagonally). A run of
    ``n`` pixels pushes at most ``n + 3`` seeds, so ``4 · a.size + 1`` bound the stack.
    """
    val = a[k]
    d = 1 if conn8 else 0
    stack = np.empty(4 * a.size + 1, np.int32)
    stack[0] = k
    n = 1
    while n > 0:
        n -= 1
        k = stack[n]
        if a[k] != val:
            continue  # filled meanwhile
        lo = k
        while a[lo - 1] == val:
            lo -= 1
        hi = k
        while a[hi + 1] == val:
            hi += 1
        a[lo : hi + 1] = new
        for row in (-p, p):  # the starts of the runs in the rows above and below
            i0, i1 = lo - d + row, hi + d + row
            if a[i0] == val:
                stack[n] = i0
                n += 1
            for i in range(i0 + 1, i1 + 1):
                if a[i] == val and a[i - 1] != val:
                    stack[n] = i
                    n += 1


def _morph_flat(src, out, h, r, p, el, erode):
    """Erosion (``erode``) or dilation of the flat image ``src`` by ``el`` (anchored at its centre) into ``out``.

    The margin of ``src`` (at least the element's reach plus one) stands for the pixels
    outside the image; the margin of ``out`` is left undefined.
    """
    eh, ew = el.shape
    ay, ax = eh // 2, ew // 2
    a, b = r * p, (r + h) * p  # the image's rows, margins included
    n = b - a
    o = out[a:b]
    fill = np.uint8(1) if erode else np.uint8(0)
    for k in range(n):
        o[k] = fill
    for i in range(eh):
        for j in range(ew):
            if el[i, j] == 0:
                continue
            off = (i - ay) * p + (j - ax)
            s = src[a + off : b + off]
            if erode:
                for k in range(n):
                    o[k] &= s[k]
            else:
                for k in range(n):
                    o[k] |= s[k]


def _embed(img, r, value, sentinel):
    h, w = img.shape
    p = w + 2 * r
    a = np.empty((h + 2 * r) * p, np.uint8)
    _frame(a, h, w, r, value, sentinel)
    for y in range(h):
        for x in range(w):
            a[(y + r) * p + x + r] = img[y, x]
    return a


def _extract(a, h, w, r):
    p = w + 2 * r
    out = np.empty((h, w), np.uint8)
    for y in range(h):
        for x in range(w):
            out[y, x] = a[(y + r) * p + x + r]
    return out


def _flood(a, x, y, conn8, new):
    """:func:`flood_flat` of the 2-D image ``a`` (uint8, in place) from ``(x, y)``: as ``cv2.floodFill(a, None, (x, y), new, 0, 0, 8 or 4)``."""
    h, w = a.shape
    val = a[y, x]
    flat = _embed(a, 1, val ^ np.uint8(1), val ^ np.uint8(1))  # a margin that stops the fill
    _flood_flat(flat, (y + 1) * (w + 2) + x + 1, w + 2, conn8, new)
    a[:, :] = _extract(flat, h, w, 1)


def _morph(src, el, erode):
    """:func:`morph_flat` of the 2-D image ``src`` (uint8 0/1): as ``cv2.erode``/``cv2.dilate`` with the default border."""
    h, w = src.shape
    r = max(el.shape[0], el.shape[1]) // 2 + 1
    fill = np.uint8(1) if erode else np.uint8(0)
    a = _embed(src, r, fill, fill)
    out = np.empty_like(a)
    _morph_flat(a, out, h, r, w + 2 * r, el, erode)
    return _extract(out, h, w, r)


frame = _frame = jit(_frame)
ring = _ring = jit(_ring)
flood_flat = _flood_flat = jit(_flood_flat)
morph_flat = _morph_flat = jit(_morph_flat)
_embed = jit(_embed)
_extract = jit(_extract)
flood = jit(_flood)
morph = jit(_morph)
