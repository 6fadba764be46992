"""Lucas–Kanade's texture bound of :mod:`.camera` (``lk_texture``), compiled (numba).

Moved here from :mod:`.camera` so that :mod:`._kernels` can choose it or its plain reference
(:func:`._reference.lk_texture`).
"""

from __future__ import annotations

import numpy as np

from ._switch import jit

__all__ = ["lk_texture"]


@jit
def _surely_below(a11, a22, a12, thr):  # pragma: no cover - compiled
    """``2 λmin + 5e-5 (A11 + A22) < thr`` for the window sums (exact integers) scaled by ``2**-20``, float64, no square root."""
    scale = 1.0 / 2**20
    fa, fb, fc = a11 * scale, a22 * scale, a12 * scale
    s = (1.0 + 5e-5) * (fa + fb) - thr  # a + b - sqrt((a - b)² + 4 c²) + 5e-5 (a + b) >= thr
    d = fa - fb
    return s < 0.0 or s * s < d * d + 4.0 * fc * fc


@jit
def lk_texture(gray, mask, win, min_eig, stop_cells, out):  # pragma: no cover - compiled  # noqa: C901
    """Where Lucas–Kanade's eigenvalue test could pass: ``out[y, x] = 1`` unless a corner at ``(x, y)`` surely fails it.

    ``cv2.calcOpticalFlowPyrLK`` (winSize ``win`` x ``win``, ``minEigThreshold=min_eig``)
    drops a point at whole pixel ``(x, y)`` of ``gray`` (uint8; its status 0) when, at level 0,
    ``minEig = λmin(Σ_w [[Ix², IxIy], [IxIy, Iy²]]) / 2**20 / win**2 < min_eig``: ``Ix, Iy``
    the unscaled Scharr derivatives (``[3, 10, 3]`` smoothing, ``[-1, 0, 1]`` difference, the
    frame reflected at its edges: ``cv2.Scharr(gray, cv2.CV_16S, …)``, OpenCV's LK
    derivatives), summed over the window centred on the point, 0 beyond the frame
    (``LKTrackerInvoker``). The sums are exact here (integers), the eigenvalue float64;
    OpenCV's float32 sums of 225 terms and its float32 eigenvalue differ from them by less
    than ``5e-5 (A11 + A22)``, which the test allows for. Only pixels where ``mask`` is
    nonzero are tested (``out`` is 0 elsewhere).

    First each 4 x 4 block of pixels is tested on the sums over the 5 x 5 blocks around it
    (they hold every window of its pixels, and a sum of more of these positive semidefinite
    terms has a larger λmin): a block that fails holds no pixel that passes. Then the pixels
    of the blocks that pass, each on its own window.

    Returns how many cells of 6 x 6 px hold a pixel that is set: an upper bound on how many
    points at least 8 px apart (``goodFeaturesToTrack``'s ``minDistance``) can pass, as two
    pixels of one cell are less than 8 px apart (at most 5·√2). It stops at ``stop_cells``
    (then ``out`` is incomplete).
    """
    h, w = gray.shape
    r = win // 2
    thr = 2.0 * min_eig * win * win * (1.0 - 1e-4)  # 2 λmin ≥ 2 min_eig win², less float32's rounding
    bh, bw = (h + 3) // 4, (w + 3) // 4
    kb = (r + 3) // 4  # blocks on each side that the windows reach into
    if (2 * kb + 1) * 16 * 4080 * 4080 >= 2**31:
        raise ValueError("lk_texture: the window is too large for its int32 sums")
    # per block: its sums (s), their sums over 2 kb + 1 blocks along the row (t), and its mask's
    # count; int32 holds them (a product is at most 4080², t at most 80 of them)
    s11 = np.zeros(bw + 2 * kb, np.int32)
    s22 = np.zeros(bw + 2 * kb, np.int32)
    s12 = np.zeros(bw + 2 * kb, np.int32)
    t11 = np.zeros((bh, bw), np.int32)
    t22 = np.zeros((bh, bw), np.int32)
    t12 = np.zeros((bh, bw), np.int32)
    sm = np.zeros((bh, bw), np.int32)
    v11 = np.zeros(bw, np.int64)  # t summed over 2 kb + 1 block rows
    v22 = np.zeros(bw, np.int64)
    v12 = np.zeros(bw, np.int64)
    q11 = np.zeros(4 * bw, np.int32)  # a row's products (0 past its end)
    q22 = np.zeros(4 * bw, np.int32)
    q12 = np.zeros(4 * bw, np.int32)
    qm = np.zeros(4 * bw, np.int32)
    ring = 1  # the derivatives of the last rows the sums reached (those the block tests read)
    while ring < 4 * (2 * kb + 1) + 4:
        ring *= 2
    ix = np.empty((ring, w), np.int32)
    iy = np.empty((ring, w), np.int32)
    t0 = np.empty(w + 2, np.int32)
    t1 = np.empty(w + 2, np.int32)
    out[:] = 0
    cells = np.zeros((h // 6 + 1, w // 6 + 1), np.uint8)
    n_cells = 0
    p11 = np.zeros((4 + 2 * r + 1, 4 + 2 * r + 1), np.int64)  # a block's region: prefix sums
    p22 = np.zeros_like(p11)
    p12 = np.zeros_like(p11)
    done = 0  # block rows summed so far (they are summed as the test reaches them: a textured frame stops early)
    for i in range(bh):
        while done < min(bh, i + kb + 1):
            s11[:] = 0
            s22[:] = 0
            s12[:] = 0
            bm = sm[done]
            for y in range(4 * done, min(h, 4 * done + 4)):
                y0 = y - 1 if y > 0 else (1 if h > 1 else 0)
                y2 = y + 1 if y < h - 1 else (h - 2 if h > 1 else 0)
                g0, g1, g2 = gray[y0], gray[y], gray[y2]
                for x in range(w):
                    a, c = np.int32(g0[x]), np.int32(g2[x])
                    t0[x + 1] = (a + c) * 3 + np.int32(g1[x]) * 10
                    t1[x + 1] = c - a
                e0, e1 = (1 if w > 1 else 0), (w - 2 if w > 1 else 0)
                t0[0], t0[w + 1] = t0[e0 + 1], t0[e1 + 1]
                t1[0], t1[w + 1] = t1[e0 + 1], t1[e1 + 1]
                rx, ry, rm = ix[y & (ring - 1)], iy[y & (ring - 1)], mask[y]
                for x in range(w):
                    dx = t0[x + 2] - t0[x]
                    dy = (t1[x + 2] + t1[x]) * 3 + t1[x + 1] * 10
                    rx[x], ry[x] = dx, dy
                    q11[x] = dx * dx
                    q22[x] = dy * dy
                    q12[x] = dx * dy
                    qm[x] = rm[x] != 0
                for j in range(bw):
                    k = 4 * j
                    s11[j + kb] += q11[k] + q11[k + 1] + q11[k + 2] + q11[k + 3]
                    s22[j + kb] += q22[k] + q22[k + 1] + q22[k + 2] + q22[k + 3]
                    s12[j + kb] += q12[k] + q12[k + 1] + q12[k + 2] + q12[k + 3]
                    bm[j] += qm[k] + qm[k + 1] + qm[k + 2] + qm[k + 3]
            r11, r22, r12 = t11[done], t22[done], t12[done]
            for d in range(2 * kb + 1):  # s is padded with kb zeros on each side
                for j in range(bw):
                    r11[j] += s11[j + d]
                    r22[j] += s22[j + d]
                    r12[j] += s12[j + d]
            done += 1
        v11[:] = 0
        v22[:] = 0
        v12[:] = 0
        for ii in range(max(0, i - kb), min(bh, i + kb + 1)):
            r11, r22, r12 = t11[ii], t22[ii], t12[ii]
            for j in range(bw):
                v11[j] += r11[j]
                v22[j] += r22[j]
                v12[j] += r12[j]
        for j in range(bw):
            if sm[i, j] == 0:
                continue
            a11, a22, a12 = v11[j], v22[j], v12[j]
            if _surely_below(a11, a22, a12, thr):
                continue
            # the block's pixels, each on its own window: prefix sums over the region they reach
            y0, y1 = max(0, 4 * i - r), min(h, 4 * i + 4 + r)
            x0, x1 = max(0, 4 * j - r), min(w, 4 * j + 4 + r)
            for yy in range(y0, y1):
                c11 = c22 = c12 = np.int64(0)
                ly = yy - y0 + 1
                for xx in range(x0, x1):
                    dx, dy = np.int64(ix[yy & (ring - 1), xx]), np.int64(iy[yy & (ring - 1), xx])
                    c11 += dx * dx
                    c22 += dy * dy
                    c12 += dx * dy
                    lx = xx - x0 + 1
                    p11[ly, lx] = p11[ly - 1, lx] + c11
                    p22[ly, lx] = p22[ly - 1, lx] + c22
                    p12[ly, lx] = p12[ly - 1, lx] + c12
            for py in range(4 * i, min(h, 4 * i + 4)):
                wy0, wy1 = max(0, py - r) - y0, min(h, py + r + 1) - y0
                for px in range(4 * j, min(w, 4 * j + 4)):
                    if mask[py, px] == 0:
                        continue
                    wx0, wx1 = max(0, px - r) - x0, min(w, px + r + 1) - x0
                    a11 = p11[wy1, wx1] - p11[wy0, wx1] - p11[wy1, wx0] + p11[wy0, wx0]
                    a22 = p22[wy1, wx1] - p22[wy0, wx1] - p22[wy1, wx0] + p22[wy0, wx0]
                    a12 = p12[wy1, wx1] - p12[wy0, wx1] - p12[wy1, wx0] + p12[wy0, wx0]
                    if _surely_below(a11, a22, a12, thr):
                        continue
                    out[py, px] = 1
                    if not cells[py // 6, px // 6]:
                        cells[py // 6, px // 6] = 1
                        n_cells += 1
                        if n_cells >= stop_cells:
                            return n_cells
    return n_cells
