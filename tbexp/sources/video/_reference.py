"""The plain references of the compiled video kernels: NumPy and OpenCV, the same arguments and results.

Each function here takes the arguments of the compiled kernel of the same name and returns
what it returns, computed the way its docstring states it (whole-array NumPy and OpenCV
calls, float32 where the kernel works in float32): ``_motion``'s per-pixel passes,
``_texture.lk_texture`` (Lucas–Kanade's texture bound), ``_morphology.closed_filled``,
``_silhouette.silhouette`` (the OpenCV path the fused kernel replaced: ``cv2.floodFill``,
``cv2.morphologyEx``, ``cv2.dilate``, ``cv2.erode``, ``cv2.boundingRect``) and the template
match's (``_match_kernels``: the masked correlation as float64 dot products, the smear one
whole-array step per shift). They are the video's kernels when ``TBEXP_VIDEO_KERNELS=plain``
(:mod:`._switch`, :mod:`._kernels`) and what the equivalence tests compare the compiled
kernels with. The binary steps inside the fused silhouette (``_binary``) have no separate
reference here: :func:`silhouette` stands for the whole fused kernel.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

__all__ = ["reduce_sums_into", "median_background", "count_at_most", "sample_median", "motion_boxes", "abs_difference",
           "rescale_to_uint8", "opened_motion", "closed_filled", "silhouette", "soft_levels", "moments", "top3_mean",
           "lk_texture", "correlation_at", "masked_correlation", "climb", "peak_of", "climb_peak", "smear", "kernel_terms"]

_CROSS = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))  # the 3 px disc: a cross


def _typed(v: Any) -> Any:
    """``v`` as numba types it: a Python float is float64 (NumPy would take it as the array's float32)."""
    if isinstance(v, np.generic):
        return v
    return np.float64(v) if isinstance(v, float) else v


def _frames(stack: np.ndarray, inv: Any, scales: np.ndarray) -> np.ndarray:
    """Frame ``i`` of block sums: ``(float32(stack[i]) * inv) * scales[i]``."""
    return (stack.astype(np.float32) * _typed(inv)) * scales[:, None, None]


def _box(moving: np.ndarray) -> tuple[int, int, int, int]:
    """``(x0, y0, x1, y1)`` of the set pixels of a 2-D mask (exclusive ends; all 0 when none is set)."""
    x, y, w, h = cv2.boundingRect(moving.view(np.uint8))
    return (x, y, x + w, y + h) if w else (0, 0, 0, 0)


def _store_boxes(moving: np.ndarray, counts: np.ndarray, boxes: np.ndarray) -> None:
    for i in range(moving.shape[0]):
        counts[i] = np.count_nonzero(moving[i])
        boxes[i] = _box(moving[i])


def _above(d: np.ndarray, thr: Any) -> np.ndarray:
    """``d > thr`` as numba compares them (a float32 against a float64 in float64)."""
    return d.astype(np.float64) > np.float64(thr)


def reduce_sums_into(img: np.ndarray, f: int, out: np.ndarray) -> tuple[np.float32, int, int]:
    """The block sums by ``f`` of a uint8 frame into ``out`` (uint16): ``(scale, smallest sum, largest sum)``; ``scale`` = 128 over the median of every fourth reduced row and column."""
    h, w = out.shape
    sums = img[: f * h, : f * w].reshape(h, f, w, f).sum(axis=(1, 3), dtype=np.int64)
    out[:] = sums
    inv = np.float32(1.0 / (f * f))
    med = np.median(sums[::4, ::4].astype(np.float32) * inv)
    scale = np.float32(128.0 / max(np.float64(med), 1.0))
    return scale, int(sums.min()), int(sums.max())


def median_background(stack: np.ndarray, inv: Any, scales: np.ndarray, step: int, pairs: np.ndarray, out: np.ndarray,
                      thr: Any = -1.0, counts: np.ndarray | None = None, boxes: np.ndarray | None = None) -> np.ndarray:
    """``out[:] = np.median(frames[::step], axis=0)``; returns ``np.abs(frames[::step] - out)[:, ::3, ::3]`` flattened.

    ``pairs`` (the compiled kernel's sorting network) is not needed. With ``thr >= 0``,
    ``step == 1`` and ``counts``, ``boxes`` given: each frame's moving pixels' count and box too.
    """
    frames = _frames(stack[::step], inv, scales[::step])
    srt = np.sort(frames, axis=0)
    k, mid = srt.shape[0], srt.shape[0] // 2
    out[:] = srt[mid] if k % 2 else np.float32(0.5) * (srt[mid - 1] + srt[mid])
    if counts is not None and boxes is not None and thr >= 0 and step == 1:
        _store_boxes(_above(np.abs(frames - out), thr), counts, boxes)
    return np.abs(frames - out)[:, ::3, ::3].ravel()


def count_at_most(v: np.ndarray, t: Any) -> int:
    """``np.count_nonzero(v <= t)``."""
    return int(np.count_nonzero(v.astype(np.float64) <= np.float64(t)))


def sample_median(v: np.ndarray) -> np.float32:
    """``np.median(v)``."""
    return np.float32(np.median(v))


def motion_boxes(stack: np.ndarray, inv: Any, scales: np.ndarray, bg: np.ndarray, thr: Any, counts: np.ndarray,
                 boxes: np.ndarray) -> None:
    """Count and box ``(x0, y0, x1, y1)`` of each frame's moving pixels ``np.abs(frames[i] - bg) > thr``."""
    _store_boxes(_above(np.abs(_frames(stack, inv, scales) - bg), thr), counts, boxes)


def abs_difference(frame: np.ndarray, inv: Any, scale: Any, bg: np.ndarray, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
    """``np.abs((float32(frame) * inv) * scale - bg)[y0:y1, x0:x1]`` (float32)."""
    d = np.abs((frame[y0:y1, x0:x1].astype(np.float32) * _typed(inv)) * _typed(scale) - bg[y0:y1, x0:x1])
    return d.astype(np.float32)


def rescale_to_uint8(img: np.ndarray, lo: Any, scale: Any) -> np.ndarray:
    """``np.clip((img - lo) * scale, 0, 255).astype(np.uint8)`` in float32 (truncated)."""
    return np.clip((img - np.float32(lo)) * np.float32(scale), np.float32(0), np.float32(255)).astype(np.uint8)


def opened_motion(frame: np.ndarray, inv: Any, scale: Any, bg: np.ndarray, thr: Any, x0: int, y0: int, x1: int,
                  y1: int) -> tuple[np.ndarray, int, int, int, int]:
    """``cv2.morphologyEx(moving, cv2.MORPH_OPEN, disc3)`` of the moving pixels on ``[y0:y1, x0:x1]`` and its bounding box ``(bx, by, bw, bh)``."""
    moving = _above(abs_difference(frame, inv, scale, bg, y0, y1, x0, x1), thr).view(np.uint8)
    opened = cv2.morphologyEx(moving, cv2.MORPH_OPEN, _CROSS)  # OpenCV's default border, as the kernel's
    bx, by, bw, bh = cv2.boundingRect(opened)
    return (opened, 0, 0, 0, 0) if bw == 0 else (opened, bx, by, bw, bh)


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (uint8) with its holes filled (:func:`~.locate.fill_holes`): all not reachable from the border outside it."""
    outside = (np.asarray(mask) == 0).view(np.uint8)
    flood = cv2.copyMakeBorder(outside, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=1)
    cv2.floodFill(flood, None, (0, 0), 2)
    return (flood[1:-1, 1:-1] != 2).view(np.uint8)


def closed_filled(mask: np.ndarray, element: np.ndarray) -> np.ndarray:
    """``fill_holes(cv2.morphologyEx(mask, cv2.MORPH_CLOSE, element)) > 0``."""
    return fill_holes(cv2.morphologyEx(np.ascontiguousarray(mask, np.uint8), cv2.MORPH_CLOSE, element)) > 0


# -- the silhouette centre (the OpenCV path the fused kernel replaced) ------------------------


def soft_levels(win: np.ndarray, dark: bool) -> tuple[bool, np.float64, np.float64, np.ndarray, tuple[int, int, int, int]]:
    """The window's levels and its pixels not darker than half-way.

    ``(ok, hi, scale, outside, (y0, y1, x0, x1))``: ``hi`` the 80th and ``lo`` the 3rd
    percentile's order statistic (of a ninth of a window over 2500 px; mirrored for a bright
    bob), ``scale = 1 / (hi - lo)``, ``outside`` (padded by a border of 1) the pixels with
    ``(hi - v) * scale <= 0.5`` (float32), the box the others span (``y1 = -1``: none).
    """
    h, w = win.shape
    flat = (win[::3, ::3] if h * w > 2500 else win).ravel()
    n = flat.size
    k_lo, k_hi = int(0.03 * (n - 1)), int(0.8 * (n - 1))
    if not dark:
        k_lo, k_hi = n - 1 - k_lo, n - 1 - k_hi
    part = np.partition(flat, (min(k_lo, k_hi), max(k_lo, k_hi)))
    hi, lo = part[k_hi], part[k_lo]
    outside = np.ones((h + 2, w + 2), np.uint8)
    if not abs(np.float64(hi) - np.float64(lo)) > 4.0:
        return False, np.float64(0.0), np.float64(0.0), outside, (h, -1, w, -1)
    scale = np.float32(1.0 / (np.float64(hi) - np.float64(lo)))
    out = (hi - win) * scale <= np.float32(0.5)
    outside[1:-1, 1:-1] = out
    rows, cols = np.flatnonzero(~out.all(axis=1)), np.flatnonzero(~out.all(axis=0))
    if not rows.size:
        return True, np.float64(hi), np.float64(scale), outside, (h, -1, w, -1)
    return True, np.float64(hi), np.float64(scale), outside, (int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1]))


def top3_mean(v: np.ndarray) -> float:
    """The mean of the three largest of ``v`` (its largest if it has fewer)."""
    if v.size < 3:
        return float(v.max())
    m = np.sort(v)
    return (float(m[-1]) + float(m[-2]) + float(m[-3])) / 3.0


def moments(win: np.ndarray, y0: int, x0: int, hi: float, scale: float, flooded: np.ndarray, filled: np.ndarray,
            ring: np.ndarray, inner: np.ndarray) -> tuple[float, float, float, int, int, int, int, float, float]:
    """``(x, y, area, left, right, top, bottom, half_x, half_y)`` of the silhouette ``filled`` on the crop at ``(y0, x0)``.

    The inside (``inner``) counts whole; the outline (``ring``, the pixels of ``filled`` or
    not darker than half-way, ``flooded``) by its darkness ``clip((hi - v) * scale, 0, 1)``.
    """
    h, w = filled.shape
    soft = np.clip((np.float32(hi) - win[y0 : y0 + h, x0 : x0 + w]) * np.float32(scale), np.float32(0), np.float32(1))
    counted = ring.astype(bool) & (filled.astype(bool) | (flooded[1:-1, 1:-1] != 0))
    v = np.where(inner.astype(bool), 1.0, np.where(counted, soft.astype(np.float64), 0.0))
    col, row = v.sum(axis=0), v.sum(axis=1)
    s = float(col.sum())
    sx = sum(float(col[x]) * x for x in range(w))
    sy = sum(float(row[y]) * y for y in range(h))
    ys, xs = np.nonzero(filled)
    return (sx / s, sy / s, s, int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max()),
            0.5 * top3_mean(row), 0.5 * top3_mean(col))


def silhouette(img: np.ndarray, wy0: int, wy1: int, wx0: int, wx1: int, dark: bool, counts: bool, open_el: np.ndarray,
               ring_el: np.ndarray, margin: int) -> tuple[bool, float, float, float, int, int, int, int, float, float]:
    """``(found, x, y, area, left, right, top, bottom, half_x, half_y)`` of the window ``img[wy0:wy1, wx0:wx1]`` (``_silhouette.silhouette``).

    The levels (:func:`soft_levels`), the pixels darker than half-way within ``margin`` of
    their box, holes filled (``cv2.floodFill`` from the border), opened by ``open_el``, the
    8-connected component nearest the window's centre, its outline ``cv2.dilate`` by
    ``ring_el``, its inside ``cv2.erode`` by the 3×3 square, then :func:`moments`.
    """
    none = (False, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0.0, 0.0)
    win = np.ascontiguousarray(img[wy0:wy1, wx0:wx1], np.float32)
    h, w = win.shape
    ok, hi, scale, outside, (y0, y1, x0, x1) = soft_levels(win, dark)
    if not ok or y1 < 0:
        return none
    y0, y1, x0, x1 = max(0, y0 - margin), min(h, y1 + margin + 1), max(0, x0 - margin), min(w, x1 + margin + 1)
    outside = np.ascontiguousarray(outside[y0 : y1 + 2, x0 : x1 + 2])
    cv2.floodFill(outside, None, (0, 0), 2)
    core = (outside[1:-1, 1:-1] != 2).view(np.uint8)
    if open_el.size > 1:
        core = cv2.morphologyEx(core, cv2.MORPH_OPEN, open_el)
    cy, cx = h // 2 - y0, w // 2 - x0
    if not (0 <= cy < y1 - y0 and 0 <= cx < x1 - x0 and core[cy, cx]):
        ys, xs = np.nonzero(core)
        if not ys.size:
            return none
        i = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
        cy, cx = int(ys[i]), int(xs[i])
    flood_mask = np.zeros((y1 - y0 + 2, x1 - x0 + 2), np.uint8)
    cv2.floodFill(core, flood_mask, (cx, cy), 1, 0, 0, 8 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    filled = flood_mask[1:-1, 1:-1]
    ring = cv2.dilate(filled, ring_el)
    inner = cv2.erode(filled, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
    x, y, s, bx0, bx1, by0, by1, ex, ey = moments(win, y0, x0, hi, scale, outside, filled, ring, inner)
    return True, x + x0, y + y0, s, bx0 + x0, bx1 + x0, by0 + y0, by1 + y0, ex, ey


# -- Lucas–Kanade's texture bound (camera) -----------------------------------------------------


def lk_texture(gray: np.ndarray, mask: np.ndarray, win: int, min_eig: float, stop_cells: int, out: np.ndarray) -> int:
    """``out`` = where Lucas–Kanade's eigenvalue test could pass (``_texture.lk_texture``), from whole-frame window sums.

    The unscaled Scharr derivatives (``cv2.Scharr``, ``CV_16S``), their products summed over
    the ``win`` x ``win`` window (exact integers, 0 beyond the frame), ``2 λmin + 5e-5 (A11 + A22)
    >= 2 min_eig win² (1 - 1e-4)`` (float64), where ``mask`` is set. Returns how many 6 x 6 px
    cells hold a set pixel, at most ``stop_cells`` (``out`` is complete here, where the
    compiled kernel stops filling it).
    """
    ix = cv2.Scharr(gray, cv2.CV_16S, 1, 0).astype(np.int64)
    iy = cv2.Scharr(gray, cv2.CV_16S, 0, 1).astype(np.int64)
    r = win // 2
    h, w = gray.shape

    def window(a: np.ndarray) -> np.ndarray:
        p = np.pad(a, r)
        c = np.zeros((p.shape[0] + 1, p.shape[1] + 1), np.int64)
        c[1:, 1:] = p.cumsum(0).cumsum(1)
        return (c[win:, win:] - c[:-win, win:] - c[win:, :-win] + c[:-win, :-win])[:h, :w]

    a, b, c = window(ix * ix) / 2**20, window(iy * iy) / 2**20, window(ix * iy) / 2**20
    two_lmin = a + b - np.sqrt((a - b) ** 2 + 4 * c * c)
    passes = (two_lmin + 5e-5 * (a + b) >= 2 * min_eig * win * win * (1 - 1e-4)) & (mask > 0)
    out[:] = passes
    ys, xs = np.nonzero(passes)
    cells = np.unique((ys // 6) * (w // 6 + 1) + xs // 6).size
    return int(min(cells, stop_cells))


# -- the template match (match.Matcher) ----------------------------------------------------------


def correlation_at(img: np.ndarray, y0: int, x0: int, th: int, tw: int, a: np.ndarray, m: np.ndarray, m2: np.ndarray,
                   sm: float, sm2: float, sa: float, var_t: float) -> float:
    """OpenCV's masked ``TM_CCOEFF_NORMED`` of the ``th × tw`` template at ``img[y0:, x0:]`` (``_match_kernels.correlation_at``): float64 dot products."""
    off = np.float64(img[y0 + th // 2, x0 + tw // 2])
    v = img[y0 : y0 + th, x0 : x0 + tw].astype(np.float64).ravel() - off
    m64, m264 = m[: th * tw].astype(np.float64), m2[: th * tw].astype(np.float64)
    s_m, s_vm2, s_m2, s_a = float(v @ m64), float(v @ m264), float((v * v) @ m264), float(v @ a[: th * tw].astype(np.float64))
    mean = s_m / sm
    var_i = s_m2 - 2.0 * mean * s_vm2 + mean * mean * sm2
    if not var_i > 1e-6 * sm2 or not var_t > 0:
        return -1.0
    return float((s_a - mean * sa) / np.sqrt(var_i * var_t))


def masked_correlation(patch: np.ndarray, a: np.ndarray, m: np.ndarray, m2: np.ndarray, sm: float, sm2: float,
                       sa: float, var_t: float) -> float:
    """:func:`correlation_at` of a whole patch (the template's size)."""
    return correlation_at(patch, 0, 0, patch.shape[0], patch.shape[1], a, m, m2, sm, sm2, sa, var_t)


def climb(roi: np.ndarray, ry: int, rx: int, th: int, tw: int, a: np.ndarray, m: np.ndarray, m2: np.ndarray, sm: float,
          sm2: float, sa: float, var_t: float, res: np.ndarray, iy: int, ix: int, max_steps: int) -> bool:
    """The hill-climb of ``_match_kernels.climb`` on :func:`correlation_at`: the best of the 3×3 places around the current one, until it is the current one."""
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


def _parabola_offset(fm: float, f0: float, fp: float) -> float:
    den = np.float64(fm) - 2.0 * np.float64(f0) + np.float64(fp)
    if not den < 0:
        return 0.0
    return min(0.5, max(-0.5, 0.5 * (np.float64(fm) - np.float64(fp)) / den))


def peak_of(res: np.ndarray, th: int, tw: int) -> tuple[float, float, np.float64, bool]:
    """:func:`~.locate.peak` of a correlation map: ``(x, y, score, on_border)`` of its first maximum in row order (``np.argmax``)."""
    h, w = res.shape
    iy, ix = divmod(int(np.argmax(res)), w)
    dx = _parabola_offset(res[iy, ix - 1], res[iy, ix], res[iy, ix + 1]) if 0 < ix < w - 1 else 0.0
    dy = _parabola_offset(res[iy - 1, ix], res[iy, ix], res[iy + 1, ix]) if 0 < iy < h - 1 else 0.0
    border = (ix == 0 or iy == 0 or ix == w - 1 or iy == h - 1) and (w > 1 or h > 1)
    return ix + dx + 0.5 * (tw - 1), iy + dy + 0.5 * (th - 1), np.float64(res[iy, ix]), border


def climb_peak(roi: np.ndarray, ry: int, rx: int, th: int, tw: int, a: np.ndarray, m: np.ndarray, m2: np.ndarray,
               sm: float, sm2: float, sa: float, var_t: float, res: np.ndarray, iy: int, ix: int,
               max_steps: int) -> tuple[bool, float, float, np.float64, bool]:
    """:func:`climb` over a fresh ``res``, then :func:`peak_of`: ``(settled, x, y, score, on_border)``."""
    res[:] = -2.0
    settled = climb(roi, ry, rx, th, tw, a, m, m2, sm, sm2, sa, var_t, res, iy, ix, max_steps)
    x, y, score, border = peak_of(res, th, tw)
    return settled, x, y, score, border


def smear(tp: np.ndarray, mp: np.ndarray, pad: int, sx: np.ndarray, sy: np.ndarray, out: np.ndarray,
          mout: np.ndarray) -> None:
    """The mean of the padded template ``tp`` and the maximum of its mask ``mp`` (size 0: none) over the shifts ``(sx[i], sy[i])``, bilinear (``_match_kernels.smear``), each shift one whole-array step."""
    h, w = out.shape
    out[:] = 0.0
    mout[:] = 0.0
    for i in range(sx.size):
        u, v = -sx[i], -sy[i]
        ix, iy = int(np.floor(u)), int(np.floor(v))
        fx, fy = np.float32(u - ix), np.float32(v - iy)
        one = np.float64(1.0)  # numba's 1 - float32: float64
        w00, w01 = (one - fx) * (one - fy), fx * (one - fy)
        w10, w11 = (one - fx) * fy, fx * fy
        y0, x0 = iy + pad, ix + pad
        r0, r1 = tp[y0 : y0 + h + 1, x0 : x0 + w + 1], tp[y0 + 1 : y0 + h + 2, x0 : x0 + w + 1]
        out += w00 * r0[:h, :w] + w01 * r0[:h, 1 : w + 1] + w10 * r1[:h, :w] + w11 * r1[:h, 1 : w + 1]
        if mp.shape[0]:
            q0, q1 = mp[y0 : y0 + h + 1, x0 : x0 + w + 1], mp[y0 + 1 : y0 + h + 2, x0 : x0 + w + 1]
            np.maximum(mout, w00 * q0[:h, :w] + w01 * q0[:h, 1 : w + 1] + w10 * q1[:h, :w] + w11 * q1[:h, 1 : w + 1],
                       out=mout, casting="same_kind")
    out /= np.float32(sx.size)


def kernel_terms(t: np.ndarray, msk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float, float]:
    """The template terms of ``_match_kernels.kernel_terms``: ``(a, m, m2, Σm, Σm², Σa, Σa·(t - mean))`` (float64 sums)."""
    tf = t.ravel()
    m = msk.ravel().astype(np.float32) if msk.shape[0] > 0 else np.ones(tf.size, np.float32)
    m2 = m * m
    m64 = m.astype(np.float64)
    sm, sm2, smt = float(m64.sum()), float(m2.astype(np.float64).sum()), float(m64 @ tf.astype(np.float64))
    mean = np.float32(smt / sm)
    tc = tf - mean
    a = (m2 * tc).astype(np.float32)
    return a, m, m2, sm, sm2, float(a.astype(np.float64).sum()), float((a * tc).astype(np.float64).sum())
