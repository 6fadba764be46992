"""The silhouette centre of :func:`~.locate.silhouette_centre` in one compiled pass (numba).

On the bob's small window (≤ ~160 px square) the cost of the silhouette centre was the
fixed overhead of many small library calls, not the pixels. :func:`silhouette` does all of
it in one call: the levels as order statistics (a histogram for uint8 windows, else
:func:`select`), the pixels darker than half-way and their bounding box, then on the crop
around them (flat images with a margin) the flood from the border that
fills the holes, the opening, the component nearest to the centre (8-connected flood),
its outline and inside, and the moments (weights of the outline and inside, bounding
box, centroid, longest chords). The binary steps give the pixels of OpenCV's
(``cv2.floodFill``, ``cv2.morphologyEx`` with ``MORPH_OPEN``, ``cv2.dilate``, ``cv2.erode``
with ``BORDER_REPLICATE``, ``cv2.boundingRect``); the tests compare the result with the
former OpenCV implementation to 1e-6 px (``tests/test_video_silhouette_fused.py``) and with
the NumPy one before it to 1e-4 px (``tests/test_video_silhouette_kernel.py``). Compiled
once per machine (``cache=True``, :func:`tbexp.signal._jit.jit`).
"""

from __future__ import annotations

import numpy as np
from numba import uintp

from ...signal._jit import jit

__all__ = ["silhouette", "select", "frame", "flood_flat", "morph_flat", "fill_holes_flat", "component8"]

#: The 3×3 square of the inside's erosion.
SQUARE3 = np.ones((3, 3), np.uint8)
#: The 5 px disc (``cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))``) of the opening and the outline.
DISC5 = np.array([[0, 0, 1, 0, 0], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [1, 1, 1, 1, 1], [0, 0, 1, 0, 0]], np.uint8)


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


# The binary steps run on flat images: an ``h × w`` image lies in a flat uint8 array of
# ``(h + 2r) × (w + 2r)`` pixels, row stride ``p = w + 2r``, pixel ``(y, x)`` at
# ``(y + r) · p + x + r``, a margin of ``r`` pixels around it. The margin holds the value the
# next step needs outside the image (1 before an erosion, 0 before a dilation or a flood),
# its outermost ring a sentinel that stops a flood without bounds checks. Each point of a
# structuring element is then one long loop over the whole image (vectorised by the
# compiler), where a 2-D image would need one short loop per row. (In this module, not in
# one of its own: numba's cache of a function is not renewed when a function it calls in
# another file changes.)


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


def _fill_holes_flat(a, h, w, r, first, last, count):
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


def _component8(a, h, w, r, cy, cx, out):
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


def _silhouette(img, wy0, wy1, wx0, wx1, dark, counts, open_el, ring_el, margin):
    """``(found, x, y, area, left, right, top, bottom, half_x, half_y)``: the silhouette centre of the window ``img[wy0:wy1, wx0:wx1]`` (see :func:`~.locate.silhouette_centre`), in the window's coordinates.

    ``open_el``: the opening's structuring element (1×1: none); ``ring_el``: that of the
    outline's dilation; ``margin``: the border (px) kept around the darker pixels' bounding
    box, where all the binary steps run (zeros outside it: the same result on fewer pixels).
    ``img`` (2-D, C-contiguous: the window is read in place, its rows contiguous) is float32
    or uint8 (its values taken as float32; ``counts``: it is uint8).
    """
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
    _row_extents(core, ch, cw, r, first, last, count)
    # holes filled (a highlight, also one near the outline): all not reached from the border
    _fill_holes_flat(core, ch, cw, r, first, last, count)
    if open_el.size > 1:
        frame(core, ch, cw, r, 1, 1)
        morph_into(core, spare, ch, r, p, open_el, True, buf)
        frame(spare, ch, cw, r, 0, 0)
        morph_into(spare, core, ch, r, p, open_el, False, buf)
    frame(core, ch, cw, r, 0, 0)
    cy, cx = h // 2 - y0, w // 2 - x0
    # the component nearest to the window's centre: that of the silhouette pixel nearest to it
    if not (0 <= cy < ch and 0 <= cx < cw and core[(cy + r) * p + cx + r]):
        cy, cx = _nearest(core, ch, cw, r, cy, cx)
        if cy < 0:
            return none
    filled = np.empty(n, np.uint8)
    by0, by1, bx0, bx1 = _component8(core, ch, cw, r, cy, cx, filled)
    outline = np.empty(n, np.uint8)
    morph_into(filled, outline, ch, r, p, ring_el, False, buf)
    frame(filled, ch, cw, r, 1, 1)
    inner = spare
    morph_into(filled, inner, ch, r, p, SQUARE3, True, buf)
    x, y, s, ex, ey = _moments(vals, hi, scale, outside, filled, outline, inner, ch, cw, r)
    return True, x + x0, y + y0, s, bx0 + x0, bx1 + x0, by0 + y0, by1 + y0, ex, ey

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
_nearest = jit(_nearest)
frame = _frame = jit(_frame)
_find = jit(_find)
fill_holes_flat = _fill_holes_flat = jit(_fill_holes_flat)
_row_extents = jit(_row_extents)
component8 = _component8 = jit(_component8)
flood_flat = _flood_flat = jit(_flood_flat)
_morph_disc5_square3 = jit(_morph_disc5_square3)
morph_into = _morph_into = jit(_morph_into)
morph_flat = _morph_flat = jit(_morph_flat)
silhouette = jit(_silhouette)
