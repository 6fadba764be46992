"""The binary steps of the silhouette kernel (:mod:`._silhouette`) on flat images (numba).

The images lie in flat uint8 arrays with a margin (see below). :func:`fill_holes_flat`
fills the holes from the gaps between each row's first and last set pixel
(:func:`row_extents`), :func:`component8` takes the 8-connected component of a pixel by a
union-find over the rows' runs, :func:`morph_into` erodes or dilates (the 5 px disc and the
3×3 square in two passes), :func:`flood_flat` is a scan-line ``cv2.floodFill``. Each gives
the pixels of OpenCV's (``tests/test_video_silhouette_fused.py``,
``tests/test_video_silhouette_runs.py``). Indices are unsigned or loops run from 0: numba
checks a signed index that may be negative for wraparound at every access, which keeps a
loop from being vectorised.
"""

from __future__ import annotations

import numpy as np

from ._switch import jit, uintp

__all__ = ["SQUARE3", "DISC5", "frame", "row_extents", "fill_holes_flat", "component8", "nearest", "flood_flat",
           "morph_into", "morph_flat"]

#: The 3×3 square of the inside's erosion.
SQUARE3 = np.ones((3, 3), np.uint8)
#: The 5 px disc (``cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))``) of the opening and the outline.
DISC5 = np.array([[0, 0, 1, 0, 0], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [0, 0, 1, 0, 0]], np.uint8)


# The binary steps run on flat images: an ``h × w`` image lies in a flat uint8 array of
# ``(h + 2r) × (w + 2r)`` pixels, row stride ``p = w + 2r``, pixel ``(y, x)`` at
# ``(y + r) · p + x + r``, a margin of ``r`` pixels around it. The margin holds the value the
# next step needs outside the image (1 before an erosion, 0 before a dilation or a flood),
# its outermost ring a sentinel that stops a flood without bounds checks. Each point of a
# structuring element is then one long loop over the whole image (vectorised by the
# compiler), where a 2-D image would need one short loop per row.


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


def _flood_flat(a, k, p, conn8, new):
    """``cv2.floodFill`` of the flat image ``a`` (row stride ``p``, in place) from pixel ``k`` with ``new``.

    Fills the pixels equal to the seed's, 4- or 8-connected, up to the sentinel ring
    (which must differ from the seed's value, as must ``new``). A scan-line fill: each
    popped seed fills its row's run and pushes the start of each run of the seed's value
    in the rows above and below (touching it: 8-connected, also diagonally). A run of
    ``n`` pixels pushes at most ``n + 3`` seeds, so ``4 · a.size + 1`` bound the stack.
    The indices are unsigned (``uintp``; the sentinel keeps them inside ``a``): numba
    checks a signed index for wraparound at every access, which made the scans 3× slower.
    """
    one = uintp(1)
    k, p = uintp(k), uintp(p)
    val = a[k]
    d = one if conn8 else uintp(0)
    stack = np.empty(4 * a.size + 1, np.uint32)
    stack[0] = k
    n = one
    while n > 0:
        n -= one
        k = uintp(stack[n])
        if a[k] != val:
            continue  # filled meanwhile
        lo = k
        while a[lo - one] == val:
            lo -= one
        hi = k
        while a[hi + one] == val:
            hi += one
        for i in range(lo, hi + one):
            a[i] = new
        for up in (True, False):  # the starts of the runs in the rows above and below
            i = lo - d - p if up else lo - d + p
            end = hi + d - p + one if up else hi + d + p + one
            if a[i] == val:  # a run entering from the left: pushed at the range's start
                stack[n] = i
                n += one
                while i < end and a[i] == val:
                    i += one
            while i < end:
                while i < end and a[i] != val:
                    i += one
                if i < end:
                    stack[n] = i
                    n += one
                    while i < end and a[i] == val:
                        i += one


def _find(parent, i):
    """The root of ``i`` in the union-find forest ``parent`` (its path halved)."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _fill_holes_flat(a, h, w, r, first, last, count):  # noqa: C901
    """Fill the holes of the flat binary image ``a`` (``h × w``, margin ``r``; in place): set each 0 not 4-connected to the image's border.

    ``first``, ``last``, ``count``: the first and the last 1 of each row (``w``, ``-1``: none)
    and how many there are. The same pixels as ``cv2.floodFill`` of the zeros from a ring
    around the image (what is not reached is a hole), without flooding the zeros around the
    silhouette: a zero left of a row's first 1 or right of its last reaches the border along
    its row. Only the runs of zeros between a row's first and last 1 (the gaps; none in a
    row across a convex silhouette) can be holes; a gap reaches the border if it touches
    such an outer zero in the row above or below (or a row without a 1), or a gap that does
    (a union-find over the gaps).
    """
    p = w + 2 * r
    gappy = False
    for y in range(h):
        gappy |= count[y] < last[y] - first[y] + 1
    if not gappy:
        return
    cap = h * (w // 2 + 1) + 1
    gs = np.empty(cap, np.int64)  # the gaps: [gs, ge) in the rows gy, in row order
    ge = np.empty(cap, np.int64)
    gy = np.empty(cap, np.int64)
    n = 0
    for y in range(h):
        if count[y] == last[y] - first[y] + 1:
            continue  # no gap
        b = uintp((y + r) * p + r)
        x = first[y] + 1
        while x < last[y]:
            if a[b + uintp(x)] == 0:
                x0 = x
                while a[b + uintp(x)] == 0:
                    x += 1
                gs[n], ge[n], gy[n] = x0, x, y
                n += 1
            else:
                x += 1
    parent = np.arange(n + 1)  # n: the border
    j0 = 0  # the first gap of the row above
    for i in range(n):
        y, s, e = gy[i], gs[i], ge[i]
        for yy in (y - 1, y + 1):
            if yy < 0 or yy >= h or s < first[yy] or e - 1 > last[yy]:
                ri, rb = _find(parent, i), _find(parent, n)
                parent[max(ri, rb)] = min(ri, rb)
        while j0 < i and gy[j0] < y - 1:
            j0 += 1
        j = j0
        while j < i and gy[j] == y - 1:
            if gs[j] < e and s < ge[j]:
                ri, rj = _find(parent, i), _find(parent, j)
                parent[max(ri, rj)] = min(ri, rj)
            j += 1
    border = _find(parent, n)
    for i in range(n):
        if _find(parent, i) != border:
            b = (gy[i] + r) * p + r
            a[b + gs[i] : b + ge[i]] = 1


def _row_extents(a, h, w, r, first, last, count):
    """Each row's first and last set pixel (``w``, ``-1``: none) and how many are set, of the flat binary image ``a`` (``h × w``, margin ``r``)."""
    p = w + 2 * r
    for y in range(h):
        c = a[(y + r) * p + r : (y + r) * p + r + w]
        m = np.int32(0)
        for x in range(w):  # numba vectorises it
            m += np.int32(c[x])
        f, l = w, -1
        if m:
            for x in range(w):  # range loops: no wraparound checks
                if c[x]:
                    f = x
                    break
            for x in range(w - 1, -1, -1):
                if c[x]:
                    l = x
                    break
        first[y], last[y], count[y] = f, l, m


def _component8(a, h, w, r, cy, cx, out):  # noqa: C901
    """``out`` (flat, as ``a``): 1 on the 8-connected component of the flat binary image ``a`` (``h × w``, margin ``r``) that holds pixel ``(cy, cx)``, else 0; returns its bounding box ``(y0, y1, x0, x1)`` (inclusive).

    The pixels of ``cv2.floodFill`` (8-connected) from that pixel, by a union-find over the
    rows' runs of set pixels: a row whose pixels are one run (across a convex silhouette)
    gives it from its first and last set pixel, unscanned.
    """
    p = w + 2 * r
    first, last, count = np.empty(h, np.int64), np.empty(h, np.int64), np.empty(h, np.int64)
    _row_extents(a, h, w, r, first, last, count)
    cap = 0
    for y in range(h):
        if count[y]:
            cap += 1 if count[y] == last[y] - first[y] + 1 else (last[y] - first[y]) // 2 + 1
    rs, re, ry = np.empty(cap + 1, np.int64), np.empty(cap + 1, np.int64), np.empty(cap + 1, np.int64)
    n = 0
    for y in range(h):
        if count[y] == 0:
            continue
        if count[y] == last[y] - first[y] + 1:
            rs[n], re[n], ry[n] = first[y], last[y] + 1, y
            n += 1
            continue
        b = uintp((y + r) * p + r)
        x = first[y]
        while x <= last[y]:
            if a[b + uintp(x)]:
                x0 = x
                while a[b + uintp(x)]:
                    x += 1
                rs[n], re[n], ry[n] = x0, x, y
                n += 1
            else:
                x += 1
    parent = np.arange(n)
    seed = 0
    j0 = 0  # the first run of the row above
    for i in range(n):
        y, s, e = ry[i], rs[i], re[i]
        if y == cy and s <= cx < e:
            seed = i
        while j0 < i and ry[j0] < y - 1:
            j0 += 1
        j = j0
        while j < i and ry[j] == y - 1:
            if rs[j] <= e and s <= re[j]:  # 8-connected: touching also diagonally
                ri, rj = _find(parent, i), _find(parent, j)
                parent[max(ri, rj)] = min(ri, rj)
            j += 1
    for k in range(out.size):
        out[k] = 0
    root = _find(parent, seed)
    y0, y1, x0, x1 = h, -1, w, -1
    for i in range(n):
        if _find(parent, i) == root:
            b = (ry[i] + r) * p + r
            out[b + rs[i] : b + re[i]] = 1
            y0, y1, x0, x1 = min(y0, ry[i]), max(y1, ry[i]), min(x0, rs[i]), max(x1, re[i] - 1)
    return y0, y1, x0, x1


def _morph_disc5_square3(src, out, h, r, p, erode, disc, t):
    """:func:`_morph_flat` by :data:`DISC5` (``disc``) or :data:`SQUARE3`: a row of 5 (3) px, then the rows above and below.

    The disc is three rows of 5 px and one pixel above and below them, the square three
    rows of 3 px: the 5 (3) px row's result ``t`` (a buffer of at least ``(h + 2) · p`` px) in one pass (from the row above the image
    to the one below it), then ``out`` from ``t`` in the three rows (and ``src`` two rows up
    and down for the disc) in a second: 2 · 5 loads per pixel where one pass per point
    of the element makes 21 (9) read-modify-writes.
    """
    a, b = r * p, (r + h) * p  # the image's rows, margins included
    n = b - a
    m = n + 2 * p
    t = t[:m]  # the row's result over [a - p, b + p)
    if disc:
        s0, s1, s2, s3, s4 = src[a - p - 2 : a - p - 2 + m], src[a - p - 1 : a - p - 1 + m], src[a - p : a - p + m], src[a - p + 1 : a - p + 1 + m], src[a - p + 2 : a - p + 2 + m]
        if erode:
            for k in range(m):
                t[k] = s0[k] & s1[k] & s2[k] & s3[k] & s4[k]
        else:
            for k in range(m):
                t[k] = s0[k] | s1[k] | s2[k] | s3[k] | s4[k]
        t0, t1, t2, u0, u1 = t[:n], t[p : p + n], t[2 * p : 2 * p + n], src[a - 2 * p : b - 2 * p], src[a + 2 * p : b + 2 * p]
        o = out[a:b]
        if erode:
            for k in range(n):
                o[k] = t0[k] & t1[k] & t2[k] & u0[k] & u1[k]
        else:
            for k in range(n):
                o[k] = t0[k] | t1[k] | t2[k] | u0[k] | u1[k]
    else:
        s0, s1, s2 = src[a - p - 1 : a - p - 1 + m], src[a - p : a - p + m], src[a - p + 1 : a - p + 1 + m]
        if erode:
            for k in range(m):
                t[k] = s0[k] & s1[k] & s2[k]
        else:
            for k in range(m):
                t[k] = s0[k] | s1[k] | s2[k]
        t0, t1, t2 = t[:n], t[p : p + n], t[2 * p : 2 * p + n]
        o = out[a:b]
        if erode:
            for k in range(n):
                o[k] = t0[k] & t1[k] & t2[k]
        else:
            for k in range(n):
                o[k] = t0[k] | t1[k] | t2[k]


def _morph_flat(src, out, h, r, p, el, erode):
    """Erosion (``erode``) or dilation of the flat image ``src`` by ``el`` (anchored at its centre) into ``out``.

    The margin of ``src`` (at least the element's reach plus one) stands for the pixels
    outside the image; the margin of ``out`` is left undefined. The 5 px disc and the 3×3
    square (the silhouette's elements) take two passes (:func:`_morph_disc5_square3`),
    any other element one pass per point.
    """
    _morph_into(src, out, h, r, p, el, erode, np.empty((h + 2) * p, np.uint8))


def _morph_into(src, out, h, r, p, el, erode, t):
    """:func:`_morph_flat` with ``t`` (at least ``(h + 2) · p`` px) the buffer of the disc's and the square's passes."""
    if el.shape == DISC5.shape and np.all(el == DISC5):
        _morph_disc5_square3(src, out, h, r, p, erode, True, t)
        return
    if el.shape == SQUARE3.shape and np.all(el == SQUARE3):
        _morph_disc5_square3(src, out, h, r, p, erode, False, t)
        return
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


def _nearest(core, h, w, r, cy, cx):
    """The set pixel of the flat ``h × w`` image ``core`` nearest to ``(cy, cx)`` (the first in row order among the nearest); ``(-1, -1)``: none."""
    p = w + 2 * r
    by, bx, best = -1, -1, np.int64(-1)
    for y in range(h):
        c = core[(y + r) * p + r : (y + r) * p + r + w]
        for x in range(w):
            if c[x]:
                d = np.int64(x - cx) ** 2 + np.int64(y - cy) ** 2
                if best < 0 or d < best:
                    by, bx, best = y, x, d
    return by, bx


nearest = _nearest = jit(_nearest)
frame = _frame = jit(_frame)
_find = jit(_find)
fill_holes_flat = _fill_holes_flat = jit(_fill_holes_flat)
row_extents = _row_extents = jit(_row_extents)
component8 = _component8 = jit(_component8)
flood_flat = _flood_flat = jit(_flood_flat)
_morph_disc5_square3 = jit(_morph_disc5_square3)
morph_into = _morph_into = jit(_morph_into)
morph_flat = _morph_flat = jit(_morph_flat)
