"""Binary morphology of the detection's blobs (:mod:`.detect`), compiled: a small region's rows as 64-bit words.

The bob's core is closed and its holes filled once per frame of the look; OpenCV's
``morphologyEx`` and ``floodFill`` spend most of their time setting up on regions this small
(a few dozen px). The result is theirs, pixel for pixel (``tests/test_video_look_equivalence.py``).
"""

from __future__ import annotations

import numpy as np

from ._switch import jit

__all__ = ["closed_filled"]


@jit
def _row_closure(r, z):  # pragma: no cover - compiled
    """``r`` grown along the row within the set bits of ``z`` (the runs of ``z`` that hold a bit of ``r``)."""
    while True:
        g = r | (((r << np.uint64(1)) | (r >> np.uint64(1))) & z)
        if g == r:
            return r
        r = g


@jit
def closed_filled(mask, element):  # pragma: no cover - compiled  # noqa: C901
    """``fill_holes(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, element)) > 0`` (:func:`~.locate.fill_holes`) for a 0/1 uint8 ``mask`` at most 64 px wide.

    The closing is OpenCV's with its default border (beyond the image the dilation sees
    nothing set, the erosion everything set; ``element`` symmetric, anchored at its centre);
    the holes are the unset pixels that no 4-connected path of unset pixels joins to the
    image's edge. Each row is one 64-bit word (bit ``x`` the pixel ``x``). Returns a bool array.
    """
    h, w = mask.shape
    eh, ew = element.shape
    ry, rx = eh // 2, ew // 2
    one = np.uint64(1)
    full = (one << np.uint64(w)) - one if w < 64 else ~np.uint64(0)
    m = np.zeros(h, np.uint64)
    for y in range(h):
        v = np.uint64(0)
        for x in range(w):
            if mask[y, x]:
                v |= one << np.uint64(x)
        m[y] = v
    dil = np.zeros(h, np.uint64)  # dil(x) = max over the element of mask(x - d)
    for y in range(h):
        v = np.uint64(0)
        for dy in range(-ry, ry + 1):
            if 0 <= y - dy < h:
                src = m[y - dy]
                for dx in range(-rx, rx + 1):
                    if element[ry + dy, rx + dx]:
                        v |= (src << np.uint64(dx)) if dx >= 0 else (src >> np.uint64(-dx))
        dil[y] = v & full
    closed = np.zeros(h, np.uint64)  # closed(x) = min over the element of dil(x + d), set beyond the edge
    for y in range(h):
        v = full
        for dy in range(-ry, ry + 1):
            if 0 <= y + dy < h:
                src = dil[y + dy] | ~full  # set beyond the right edge
                for dx in range(-rx, rx + 1):
                    if element[ry + dy, rx + dx]:
                        if dx >= 0:
                            v &= src >> np.uint64(dx) | ~(~np.uint64(0) >> np.uint64(dx))
                        else:
                            v &= (src << np.uint64(-dx)) | ((one << np.uint64(-dx)) - one)  # set beyond the left edge
        closed[y] = v & full
    # the unset pixels reachable from the edge, 4-connected: sweeps down and up until nothing grows
    z = np.empty(h, np.uint64)
    reach = np.zeros(h, np.uint64)
    edge = one | (one << np.uint64(w - 1))
    for y in range(h):
        z[y] = ~closed[y] & full
        reach[y] = _row_closure(z[y] & (full if y == 0 or y == h - 1 else edge), z[y])
    grown = True
    while grown:
        grown = False
        for y in range(1, h):
            g = _row_closure(reach[y] | (reach[y - 1] & z[y]), z[y])
            if g != reach[y]:
                reach[y] = g
                grown = True
        for y in range(h - 2, -1, -1):
            g = _row_closure(reach[y] | (reach[y + 1] & z[y]), z[y])
            if g != reach[y]:
                reach[y] = g
                grown = True
    out = np.empty((h, w), np.bool_)
    for y in range(h):
        r = reach[y]
        for x in range(w):
            out[y, x] = ((r >> np.uint64(x)) & one) == 0
    return out
