"""Per-pixel passes of the detection look (:mod:`.detect`), fused into numba kernels.

The look reduces some fifty luma frames, takes their per-pixel median and thresholds every
frame's difference from it. Done with whole-array numpy operations this converts, copies and
sorts the frames several times over; here each pass reads every pixel once and writes only
what the next step needs. The results are those of the numpy expressions named in each
kernel's docstring (float32 arithmetic in the same order), not approximations of them.
"""

from __future__ import annotations

import numpy as np

from ._switch import jit

__all__ = ["reduce_sums_into", "median_background", "sorting_network", "median_network", "sample_median", "count_at_most",
           "motion_boxes", "opened_motion", "abs_difference", "rescale_to_uint8"]


@jit
def _block_sums_into(img, f, out):  # pragma: no cover - compiled
    """``out`` = the ``f`` x ``f`` block sums of a uint8 ``img`` (``f <= 16``); returns their least and largest.

    Each block row's ``f`` rows are added first (uint16, along the whole row: vectorises),
    then each block's ``f`` columns of that sum.
    """
    h, w = out.shape
    v = np.empty(f * w, np.uint16)
    s_min, s_max = np.int32(2**31 - 1), np.int32(0)
    for y in range(h):
        r = img[f * y]
        for x in range(f * w):
            v[x] = np.uint16(r[x])
        for dy in range(1, f):
            r = img[f * y + dy]
            for x in range(f * w):
                v[x] += np.uint16(r[x])
        o = out[y]
        lo, hi = np.uint16(65535), np.uint16(0)
        if f == 3:
            for x in range(w):
                t = np.uint16(v[3 * x] + v[3 * x + 1] + v[3 * x + 2])
                o[x] = t
                lo = min(lo, t)
                hi = max(hi, t)
        elif f == 4:
            for x in range(w):
                t = np.uint16(v[4 * x] + v[4 * x + 1] + v[4 * x + 2] + v[4 * x + 3])
                o[x] = t
                lo = min(lo, t)
                hi = max(hi, t)
        else:
            for x in range(w):
                t = np.uint16(0)
                for dx in range(f):
                    t += v[f * x + dx]
                o[x] = t
                lo = min(lo, t)
                hi = max(hi, t)
        s_min = min(s_min, np.int32(lo))
        s_max = max(s_max, np.int32(hi))
    return s_min, s_max


@jit
def _pair_sums_into(img, out):  # pragma: no cover - compiled
    """``out`` = the 2 x 2 block sums of a C-contiguous uint8 ``img``; returns their least and largest.

    Each row is read as uint16 (two neighbouring pixels a word: their sum is its low byte
    plus its high byte), which vectorises.
    """
    h, w = out.shape
    s_min, s_max = np.int32(2**31 - 1), np.int32(0)
    m8 = np.uint16(255)
    for y in range(h):
        a = img[2 * y, : 2 * w].view(np.uint16)
        b = img[2 * y + 1, : 2 * w].view(np.uint16)
        o = out[y]
        lo, hi = np.uint16(65535), np.uint16(0)
        for x in range(w):
            u, v = a[x], b[x]
            t = np.uint16((u & m8) + (u >> np.uint16(8)) + (v & m8) + (v >> np.uint16(8)))
            o[x] = t
            lo = min(lo, t)
            hi = max(hi, t)
        s_min = min(s_min, np.int32(lo))
        s_max = max(s_max, np.int32(hi))
    return s_min, s_max


@jit
def reduce_sums_into(img, f, out):  # pragma: no cover - compiled
    """Block sums by ``f`` of a uint8 frame into ``out`` (uint16); returns ``(scale, smallest sum, largest sum)``.

    The frame as :func:`~.detect.normalise_brightness` of :func:`~.match.reduce_block` makes it
    is ``(float32(sum) * float32(1 / f**2)) * scale`` (OpenCV's ``INTER_AREA`` for an integer
    factor, then the brightness's factor, in float32): ``scale`` is ``128`` over the median
    of every fourth reduced row and column, found from a histogram of their block sums.
    ``img`` C-contiguous for ``f = 2`` (its rows are read two pixels a word).
    """
    h, w = out.shape
    inv = np.float32(1.0 / (f * f))
    if f == 2:
        s_min, s_max = _pair_sums_into(img, out)
    elif f > 2:
        s_min, s_max = _block_sums_into(img, f, out)
    else:
        s_min, s_max = np.int32(2**31 - 1), np.int32(0)
        for y in range(h):
            r, o = img[y], out[y]
            for x in range(w):
                v = np.int32(r[x])
                o[x] = np.uint16(v)
                s_min = min(s_min, v)
                s_max = max(s_max, v)
    hist = np.zeros(255 * f * f + 1, np.int64)
    for yi in range(0, h, 4):
        for xi in range(0, w, 4):
            hist[out[yi, xi]] += 1
    n = ((h + 3) // 4) * ((w + 3) // 4)
    # np.median: the middle value, or the mean (float32) of the two middle values
    want_lo, want_hi = (n - 1) // 2, n // 2
    lo_sum = hi_sum = -1
    c = 0
    for s in range(hist.shape[0]):
        c += hist[s]
        if lo_sum < 0 and c > want_lo:
            lo_sum = s
        if c > want_hi:
            hi_sum = s
            break
    a = np.float32(lo_sum) * inv
    b = np.float32(hi_sum) * inv
    med = a if n % 2 else (a + b) / np.float32(2.0)
    scale = np.float32(128.0 / max(np.float64(med), 1.0))
    return scale, s_min, s_max


@jit
def median_background(stack, inv, scales, step, pairs, out, thr=-1.0, counts=None, boxes=None):  # pragma: no cover - compiled  # noqa: C901
    """``out[:] = np.median(frames[::step], axis=0)`` (float32; the mean of the middle two for an even count).

    Frame ``i`` is ``(float32(stack[i]) * inv) * scales[i]`` (float32; block sums and their
    factors, or float frames with ``inv = scales[i] = 1``).

    Each row's values go through the compare-exchange network ``pairs`` (:func:`sorting_network`,
    or :func:`median_network`: the part of it that places the middle values), applied to whole
    rows at once. Returns the noise sample:
    ``np.abs(frames[::step] - out)[:, ::3, ::3]``, flattened in another order (its median is the same).
    """
    n_all, h, w = stack.shape
    k = (n_all + step - 1) // step
    buf = np.empty((k, w), np.float32)
    mid = k // 2
    ws = (w + 2) // 3
    noise = np.empty(k * ((h + 2) // 3) * ws, np.float32)
    motion = thr >= 0 and step == 1
    raw = np.empty((k if motion else 0, w), np.float32)  # the frames' row, before the network reorders it
    cols = np.zeros((k if motion else 0, w), np.uint8)
    y0s = np.full(k if motion else 0, h, np.int64)
    y1s = np.zeros(k if motion else 0, np.int64)
    cnt = np.zeros(k if motion else 0, np.int64)
    q = 0
    for y in range(h):
        for i in range(k):
            r, sc, bi = stack[i * step, y], scales[i * step], buf[i]
            for x in range(w):
                bi[x] = (np.float32(r[x]) * inv) * sc
            if motion:
                raw[i] = bi
        for p in range(pairs.shape[0]):
            i, j = pairs[p, 0], pairs[p, 1]
            bi, bj = buf[i], buf[j]
            for x in range(w):
                a, b = bi[x], bj[x]
                bi[x] = min(a, b)
                bj[x] = max(a, b)
        if k % 2:
            out[y] = buf[mid]
        else:
            for x in range(w):
                out[y, x] = np.float32(0.5) * (buf[mid - 1, x] + buf[mid, x])
        if y % 3 == 0:  # the frames' differences from their median, at every third pixel
            for i in range(k):
                for x in range(0, w, 3):
                    noise[q] = abs(buf[i, x] - out[y, x])
                    q += 1
        if motion:
            b = out[y]
            for i in range(k):
                ri, ci = raw[i], cols[i]
                rc = np.int64(0)
                for x in range(w):
                    v = np.uint8(abs(ri[x] - b[x]) > thr)
                    rc += np.int64(v)
                    ci[x] |= v
                if rc:
                    cnt[i] += rc
                    y0s[i] = min(y0s[i], y)
                    y1s[i] = y + 1
    if counts is not None and boxes is not None:  # noqa: SIM102 - numba prunes this (not the `motion` test) when they are not given
        if motion:
            for i in range(k):
                _store_box(cols[i], cnt[i], y0s[i], y1s[i], i, counts, boxes)
    return noise


@jit
def _store_box(cols, c, y0, y1, i, counts, boxes):  # pragma: no cover - compiled
    """``counts[i] = c`` and ``boxes[i]`` = ``(x0, y0, x1, y1)`` from the columns ``cols`` that move (all 0 when none does)."""
    w = cols.shape[0]
    counts[i] = c
    x0, x1 = 0, 0
    if c:
        while cols[x0] == 0:
            x0 += 1
        x1 = w
        while cols[x1 - 1] == 0:
            x1 -= 1
    else:
        y0 = y1 = 0
    boxes[i, 0], boxes[i, 1], boxes[i, 2], boxes[i, 3] = x0, y0, x1, y1


def sorting_network(n: int) -> np.ndarray:
    """Batcher's odd-even merge sort for ``n`` values: compare-exchange pairs ``(i, j)``, ``i < j`` (int64, shape (m, 2)).

    The network for the next power of two, without the pairs that reach past ``n`` (those
    positions would hold +inf, which a compare-exchange leaves in place).
    """
    size = 1
    while size < n:
        size *= 2
    pairs = []
    p = 1
    while p < size:
        k = p
        while k >= 1:
            for j in range(k % p, size - k, 2 * k):
                for i in range(min(k, size - j - k)):
                    a, b = i + j, i + j + k
                    if a // (2 * p) == b // (2 * p) and b < n:
                        pairs.append((a, b))
            k //= 2
        p *= 2
    return np.array(pairs, np.int64).reshape(-1, 2)


def median_network(n: int) -> np.ndarray:
    """The pairs of :func:`sorting_network` that the middle value(s) depend on: the same median, fewer compare-exchanges.

    A compare-exchange whose two positions no later kept pair (nor the middle) reads does not
    change the middle; the others are kept, in their order. The values stay a permutation of
    the input (each pair swaps or keeps two).
    """
    need = {n // 2} if n % 2 else {n // 2 - 1, n // 2}
    keep = []
    for i, j in sorting_network(n)[::-1].tolist():
        if i in need or j in need:
            keep.append((i, j))
            need |= {i, j}
    return np.array(keep[::-1], np.int64).reshape(-1, 2)


@jit
def count_at_most(v, t):  # pragma: no cover - compiled
    """How many of ``v`` are at most ``t``: ``np.count_nonzero(v <= t)``."""
    n = 0
    for i in range(v.size):
        n += v[i] <= t
    return n


@jit
def _kth_smallest(v, k):  # pragma: no cover - compiled
    """The ``k``-th smallest of the non-negative float32 values ``v`` (a radix select on their bits,
    16 at a time) and how many of ``v`` are at most that value."""
    bits = v.view(np.uint32)  # the order of non-negative floats is that of their bits
    hist = np.zeros(65536, np.int32)
    for i in range(v.size):
        hist[bits[i] >> 16] += 1
    below, high = 0, 0
    while below + hist[high] <= k:
        below += hist[high]
        high += 1
    hist[:] = 0
    for i in range(v.size):
        if (bits[i] >> 16) == high:
            hist[bits[i] & 0xFFFF] += 1
    low = 0
    while below + hist[low] <= k:
        below += hist[low]
        low += 1
    out = np.empty(1, np.uint32)
    out[0] = (np.uint32(high) << np.uint32(16)) | np.uint32(low)
    return out.view(np.float32)[0], below + hist[low]


@jit
def sample_median(v):  # pragma: no cover - compiled
    """``np.median(v)`` of non-negative float32 values (the mean, float32, of the middle two for an even count)."""
    n = v.size
    a, n_le = _kth_smallest(v, (n - 1) // 2)
    if n % 2:
        return a
    b = a if n_le > n // 2 else _kth_smallest(v, n // 2)[0]
    return (a + b) / np.float32(2.0)


@jit
def motion_boxes(stack, inv, scales, bg, thr, counts, boxes):  # pragma: no cover - compiled
    """Count and bounding box of each frame's moving pixels, ``np.abs(frames[i] - bg) > thr`` (float32), not stored.

    Frame ``i`` as in :func:`median_background`.

    ``boxes[i] = (x0, y0, x1, y1)`` (``x1, y1`` exclusive; all 0 when none moves).
    """
    n_all, h, w = stack.shape
    cols = np.empty(w, np.uint8)
    for i in range(n_all):
        c = 0
        y0, y1 = h, 0
        cols[:] = 0
        for y in range(h):
            r, b, sc = stack[i, y], bg[y], scales[i]
            rc = np.int64(0)
            for x in range(w):
                v = np.uint8(abs((np.float32(r[x]) * inv) * sc - b[x]) > thr)
                rc += np.int64(v)
                cols[x] |= v
            if rc:
                c += int(rc)
                y0 = min(y0, y)
                y1 = y + 1
        _store_box(cols, c, y0, y1, i, counts, boxes)


@jit
def abs_difference(frame, inv, scale, bg, y0, y1, x0, x1):  # pragma: no cover - compiled
    """``np.abs((float32(frame) * inv) * scale - bg)[y0:y1, x0:x1]`` (float32), computed on the region only."""
    out = np.empty((y1 - y0, x1 - x0), np.float32)
    for y in range(y1 - y0):
        r, b, o = frame[y0 + y], bg[y0 + y], out[y]
        for x in range(x1 - x0):
            o[x] = abs((np.float32(r[x0 + x]) * inv) * scale - b[x0 + x])
    return out


@jit
def rescale_to_uint8(img, lo, scale):  # pragma: no cover - compiled
    """``np.clip((img - lo) * scale, 0, 255).astype(np.uint8)`` for a float32 ``img`` (float32 arithmetic; truncated)."""
    h, w = img.shape
    out = np.empty((h, w), np.uint8)
    lo32, s32 = np.float32(lo), np.float32(scale)
    for y in range(h):
        for x in range(w):
            v = (img[y, x] - lo32) * s32
            out[y, x] = np.uint8(min(max(v, np.float32(0.0)), np.float32(255.0)))
    return out


@jit
def opened_motion(frame, inv, scale, bg, thr, x0, y0, x1, y1):  # pragma: no cover - compiled
    """The moving pixels ``np.abs((float32(frame) * inv) * scale - bg) > thr`` on ``[y0:y1, x0:x1]``, opened by the 3 px disc (a cross).

    As ``cv2.morphologyEx(mask, cv2.MORPH_OPEN, disc3)`` of the whole frame's mask, cut to the
    region, when the region holds all moving pixels with a margin of one pixel (or the image's
    edge): beyond the image's edge the erosion sees set pixels and the dilation none, as with
    OpenCV's default border. Returns ``(opened, bx, by, bw, bh)``: the opened mask (uint8,
    region coordinates) and its bounding box (``bw = 0`` if nothing is left).
    """
    h, w = y1 - y0, x1 - x0
    raw = np.ones((h + 2, w + 2), np.uint8)  # the erosion's edge: set
    for y in range(h):
        r, b, o = frame[y0 + y], bg[y0 + y], raw[y + 1]
        for x in range(w):
            o[x + 1] = np.uint8(abs((np.float32(r[x0 + x]) * inv) * scale - b[x0 + x]) > thr)
    ero = np.zeros((h + 2, w + 2), np.uint8)  # the dilation's edge: empty
    for y in range(1, h + 1):
        up, mid, down, o = raw[y - 1], raw[y], raw[y + 1], ero[y]
        for x in range(1, w + 1):
            o[x] = mid[x] & up[x] & down[x] & mid[x - 1] & mid[x + 1]
    out = np.empty((h, w), np.uint8)
    cols = np.zeros(w, np.uint8)
    by0, by1 = h, 0
    for y in range(h):
        up, mid, down, o = ero[y], ero[y + 1], ero[y + 2], out[y]
        any_ = np.uint8(0)
        for x in range(w):
            v = mid[x + 1] | up[x + 1] | down[x + 1] | mid[x] | mid[x + 2]
            o[x] = v
            cols[x] |= v
            any_ |= v
        if any_:
            by0 = min(by0, y)
            by1 = y + 1
    if by1 == 0:
        return out, 0, 0, 0, 0
    bx0, bx1 = 0, w
    while cols[bx0] == 0:
        bx0 += 1
    while cols[bx1 - 1] == 0:
        bx1 -= 1
    return out, bx0, by0, bx1 - bx0, by1 - by0
