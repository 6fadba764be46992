"""Does the camera move? The background's own motion, from tracked corner features.

A pendulum is measured against a fixed camera: a camera that pans, drifts or is held in the
hand moves every pixel of the background, and the tracker would read that motion as the
bob's. A slow pan of a soft, defocused background changes few pixels by much, so frame
differencing alone does not see it. Here the background's corners (Shi–Tomasi features
away from the moving bob) are followed from the first frame to later ones with pyramidal
Lucas–Kanade optical flow; their median displacement is the camera's motion. The bob covers
a minority of the features, so the median ignores it.

A step whose corners cannot pass Lucas–Kanade's eigenvalue test (a plain wall) counts for
nothing; that is known before the corners are picked (:func:`lk_texture`, a bound from the
frame's gradients) or before they are followed (the test alone), which saves the corner
search and the pyramids where there is nothing to follow. The result is the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ...signal._jit import jit
from ._kernels import rescale_to_uint8

__all__ = ["CameraMotion", "SceneFollower", "camera_motion", "invert_points", "lk_texture", "scene_motion", "to_full_resolution"]


@dataclass(frozen=True)
class CameraMotion:
    """The background's largest median displacement against the first frame.

    Attributes
    ----------
    shift : float
        Largest median displacement of the background features (px, the frames' scale).
    dx, dy : float
        Its components (px).
    position : int
        Position, in the frames given, where it was seen.
    n_features : int
        Background features followed (0: too little texture to tell; ``shift`` is 0).
    """

    shift: float
    dx: float
    dy: float
    position: int
    n_features: int


_LK = dict(winSize=(15, 15), maxLevel=2, minEigThreshold=1e-3,
           criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
#: Lucas–Kanade's level-0 test alone: the points it keeps (status 1) are those ``_LK`` does not
#: drop at level 0 for their window or eigenvalue (no pyramid, no iteration).
_LK_LEVEL0 = dict(_LK, maxLevel=0, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 0, 0.01))


@jit
def _surely_below(a11, a22, a12, thr):  # pragma: no cover - compiled
    """``2 λmin + 5e-5 (A11 + A22) < thr`` for the window sums (exact integers) scaled by ``2**-20``, float64, no square root."""
    scale = 1.0 / 2**20
    fa, fb, fc = a11 * scale, a22 * scale, a12 * scale
    s = (1.0 + 5e-5) * (fa + fb) - thr  # a + b - sqrt((a - b)² + 4 c²) + 5e-5 (a + b) >= thr
    d = fa - fb
    return s < 0.0 or s * s < d * d + 4.0 * fc * fc


@jit
def lk_texture(gray, mask, win, min_eig, stop_cells, out):  # pragma: no cover - compiled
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


# A step is skipped (below) when fewer than min_features of its corners pass Lucas–Kanade's
# eigenvalue test at level 0: their status is then 0 whatever the next frame. On a plain wall
# that is known before goodFeaturesToTrack picks them, else from the level-0 test alone.


def _too_plain(gray: np.ndarray, mask: np.ndarray, min_features: int) -> bool:
    """Fewer than ``min_features`` corners that ``goodFeaturesToTrack`` can pick (8 px apart, in ``mask``) pass the test."""
    textured = np.empty(gray.shape, np.uint8)
    return lk_texture(gray, mask, _LK["winSize"][0], _LK["minEigThreshold"], min_features, textured) < min_features


def _too_few_pass(gray: np.ndarray, pts: np.ndarray, min_features: int) -> bool:
    """Fewer than ``min_features`` of the corners ``pts`` pass the test (``_LK_LEVEL0``: the same test, alone)."""
    _, st0, _ = cv2.calcOpticalFlowPyrLK(gray, gray, pts, None, **_LK_LEVEL0)
    return int(st0.sum()) < min_features


def _dominant_flow(flow: np.ndarray, tol: float = 0.5) -> tuple[float, float]:
    """The displacement most corners share (within ``tol`` px): the mode, not the median.

    The static wall, door frame and shelf agree on one displacement; the bob's string, its
    shadow and their crossings with edges each move their own way, and in a sparse scene
    they can be as many as the static corners, which would pull a median off.
    """
    d = np.hypot(flow[:, None, 0] - flow[None, :, 0], flow[:, None, 1] - flow[None, :, 1])
    best = int(np.argmax((d < tol).sum(axis=1)))
    dx, dy = np.median(flow[d[best] < tol], axis=0)
    return float(dx), float(dy)


def camera_motion(
    frames: Sequence[np.ndarray] | np.ndarray,
    bob: Sequence[tuple[float, float] | None] | None = None,
    radius: float = 0.0,
    *,
    n_checks: int = 6,
    max_features: int = 100,
    min_features: int = 12,
    value_range: tuple[float, float] | None = None,
) -> CameraMotion:
    """Measure how far the background moves from the first frame over the frames given.

    Parameters
    ----------
    frames : sequence of ndarray
        Gray frames (uint8, or float in any range: all are rescaled to 0–255 the same way),
        all of one shape, in time order; only those the steps use are read (with ``value_range``).
    bob : sequence of (float, float) or None, optional
        The bob's position (px) in each frame, ``None`` where unknown. Corners within
        ``radius`` of it, before or after a step, are left out: on a smooth wall the bob's
        corners would otherwise outnumber the wall's. Without it, the pixels of each frame
        that differ from the clip's median are left out instead.
    radius : float
        The bob's radius plus a margin (px).
    n_checks : int
        Steps the clip is cut into; the camera's path is summed over them.
    max_features, min_features : int
        At most this many corners are followed; a step with fewer than ``min_features``
        background corners is skipped (too little texture to tell), and with none left
        the result says 0 px.
    value_range : (float, float), optional
        The frames' smallest and largest value, if known (else they are found; float frames
        are rescaled from this range to 0–255).

    Returns
    -------
    CameraMotion

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> scene = cv2.GaussianBlur((rng.random((300, 400)) * 255).astype(np.uint8), (0, 0), 2)
    >>> pan = [scene[20:220, 20 + k:320 + k] for k in range(0, 20, 2)]  # the view moves 2 px a frame
    >>> m = camera_motion(pan)
    >>> round(m.dx), round(m.dy), m.shift > 15
    (-18, 0, True)
    """
    n = len(frames)
    if n < 2:
        return CameraMotion(0.0, 0.0, 0.0, 0, 0)
    if value_range is None:
        lo = min(float(np.min(f)) for f in frames)
        hi = max(float(np.max(f)) for f in frames)
    else:
        lo, hi = float(value_range[0]), float(value_range[1])
    scale = 255.0 / (hi - lo) if hi > lo else 1.0
    # the steps below use a few of the frames: only those are converted (and read)
    steps = np.unique(np.linspace(0, n - 1, n_checks + 1).round().astype(int))
    used = set(steps.tolist()) if bob is not None else set(range(0, n, max(1, n // 32))) | set(steps.tolist())

    def to_gray(f: np.ndarray) -> np.ndarray:
        if f.dtype == np.uint8:
            return f
        if f.dtype == np.float32 and f.ndim == 2:
            return rescale_to_uint8(f, lo, scale)
        return np.clip((f.astype(np.float32) - lo) * scale, 0, 255).astype(np.uint8)

    gray = {i: to_gray(np.asarray(frames[i])) for i in sorted(used)}
    med = None if bob is not None else np.median(np.stack([gray[i] for i in range(0, n, max(1, n // 32))]), axis=0)

    def near_bob(i: int, pts: np.ndarray) -> np.ndarray:
        if bob is None or bob[i] is None:
            return np.zeros(len(pts), bool)
        return np.hypot(pts[:, 0] - bob[i][0], pts[:, 1] - bob[i][1]) < radius

    def background_corners(i: int) -> np.ndarray | None:
        mask = np.full(gray[i].shape, 255, np.uint8)
        if med is not None:  # the bob in frame i: where it differs from the clip's median
            diff = np.abs(gray[i].astype(np.float32) - med)
            moving = (diff > max(6.0, 6.0 * 1.4826 * float(np.median(diff)))).astype(np.uint8)
            mask[cv2.dilate(moving, np.ones((15, 15), np.uint8)) > 0] = 0
        elif bob[i] is not None:
            cv2.circle(mask, (int(round(bob[i][0])), int(round(bob[i][1]))), int(np.ceil(radius)), 0, -1)
        if _too_plain(gray[i], mask, min_features):
            return None
        pts = cv2.goodFeaturesToTrack(gray[i], max_features, 0.01, 8, mask=mask)
        if pts is None or len(pts) < min_features or _too_few_pass(gray[i], pts, min_features):
            return None
        return pts.reshape(-1, 2)

    # the camera's path, step by step between frames a few px apart (Lucas–Kanade follows
    # small steps reliably), summed
    best = CameraMotion(0.0, 0.0, 0.0, 0, 0)
    cx = cy = 0.0
    n_used = 0
    for a, b in zip(steps[:-1], steps[1:], strict=True):
        pts = background_corners(int(a))
        if pts is None or len(pts) < min_features:
            continue
        p0 = pts.astype(np.float32).reshape(-1, 1, 2)
        p1, st1, _ = cv2.calcOpticalFlowPyrLK(gray[a], gray[b], p0, None, **_LK)
        p1 = p1.reshape(-1, 2)
        # a corner counts if it has texture (LK's eigenvalue threshold), is away from the bob and
        # comes back to where it started when followed the other way (a smooth wall's noise does
        # not); only the corners that can still count are followed back (each on its own)
        ok = (st1.ravel() == 1) & ~near_bob(int(b), p1)
        if ok.sum() < min_features:
            continue
        back, st2, _ = cv2.calcOpticalFlowPyrLK(gray[b], gray[a], p1[ok].reshape(-1, 1, 2), None, **_LK)
        round_trip = np.hypot(*(back.reshape(-1, 2) - p0.reshape(-1, 2)[ok]).T)
        ok[ok] = (st2.ravel() == 1) & (round_trip < 0.5)
        if ok.sum() < min_features:
            continue
        n_used = max(n_used, int(ok.sum()))
        dx, dy = _dominant_flow((p1 - pts)[ok])
        cx, cy = cx + float(dx), cy + float(dy)
        if np.hypot(cx, cy) > best.shift:
            best = CameraMotion(float(np.hypot(cx, cy)), cx, cy, int(b), 0)
    return CameraMotion(best.shift, best.dx, best.dy, best.position, n_used)


#: A background needs at least this many corners agreeing on one motion (RANSAC inliers)
#: to count as stable; fewer, and the camera's motion cannot be told from the scene's.
MIN_STABLE_FEATURES = 8


def _similarity(p0: np.ndarray, p1: np.ndarray, lk_status: np.ndarray) -> tuple[np.ndarray | None, int]:
    """The similarity transform (2x3) from ``p0`` to ``p1`` by RANSAC (1 px), and its inliers; ``None`` if too few."""
    ok = lk_status.ravel() == 1
    if ok.sum() < MIN_STABLE_FEATURES:
        return None, int(ok.sum())
    a, inl = cv2.estimateAffinePartial2D(p0[ok], p1[ok], method=cv2.RANSAC, ransacReprojThreshold=1.5,
                                         maxIters=500, confidence=0.995)
    n_in = int(inl.sum()) if inl is not None else 0
    if a is None or n_in < MIN_STABLE_FEATURES:
        return None, n_in
    return a, n_in


class SceneFollower:
    """The camera's motion against a reference frame, from its static background.

    The background's corners (``cv2.goodFeaturesToTrack``, away from the movers: ``mask``
    0 there) are found once in the reference frame and followed into each later frame by
    pyramidal Lucas–Kanade optical flow (``cv2.calcOpticalFlowPyrLK``); a similarity transform
    (``cv2.estimateAffinePartial2D`` with RANSAC: the movers' corners, if any, are its
    outliers) maps the reference to the frame. Frames are given as uint8 gray at a reduced
    scale ``factor`` (full-resolution px per px); the transforms are in full-resolution px.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> scene = cv2.GaussianBlur((rng.random((300, 400)) * 255).astype(np.uint8), (0, 0), 2)
    >>> sf = SceneFollower(scene[20:220, 20:320], factor=1)
    >>> a = sf.transform(scene[23:223, 25:325])  # the view moved by (+5, +3) px: the scene by (-5, -3)
    >>> round(float(a[0, 2]), 1), round(float(a[1, 2]), 1)
    (-5.0, -3.0)
    """

    def __init__(self, ref: np.ndarray, factor: int = 1, mask: np.ndarray | None = None, max_features: int = 200):
        self.factor, self.max_features = int(factor), int(max_features)
        self._key(ref, np.eye(3), mask)
        self.n_features = self.n_key
        self.last: np.ndarray | None = None

    def _key(self, gray: np.ndarray, to_key: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Make ``gray`` the key frame the corners are followed from; ``to_key`` (3x3) maps the reference to it."""
        self.ref, self.to_key = gray, to_key
        self.pts = cv2.goodFeaturesToTrack(gray, self.max_features, 0.001, 8, mask=mask, blockSize=7)
        if self.pts is None:
            self.pts = np.empty((0, 1, 2), np.float32)
        self.n_key = int(len(self.pts))

    def transform(self, gray: np.ndarray) -> np.ndarray | None:
        """The 2x3 similarity from the reference frame's background to ``gray``'s (full-resolution px), ``None`` if no stable background."""
        a = self.transform_reduced(gray)
        return None if a is None else to_full_resolution(a, self.factor)

    def transform_reduced(self, gray: np.ndarray) -> np.ndarray | None:
        """:meth:`transform` in the reduced frames' own px.

        The corners are followed from a key frame (first the reference); when fewer than half
        of them are still found (a pan carries them out of view), ``gray`` becomes the key frame
        and the transforms are chained through it.
        """
        if self.n_key < MIN_STABLE_FEATURES:
            return None
        p1, st, _ = cv2.calcOpticalFlowPyrLK(self.ref, gray, self.pts, None, winSize=(21, 21), maxLevel=3,
                                             criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
        if p1 is None:
            return None
        a, n_in = _similarity(self.pts, p1, st)
        if a is None:
            return None
        total = np.vstack([a, [0.0, 0.0, 1.0]]) @ self.to_key
        if n_in < 0.5 * self.n_key:
            self._key(gray, total)
        self.last = total[:2]
        return total[:2]


def to_full_resolution(a: np.ndarray, f: int) -> np.ndarray:
    """A 2x3 transform of reduced px (pixel centres at ``f·x + (f-1)/2``) in full-resolution px."""
    if f == 1:
        return a
    c = 0.5 * (f - 1)
    lin = a[:, :2]
    return np.hstack([lin, (f * a[:, 2] + c - lin @ np.array([c, c]))[:, None]])


def invert_points(a: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points ``(x, y)`` of a frame mapped back by the inverse of ``a`` (reference to frame): the reference's (the scene's) px."""
    inv = cv2.invertAffineTransform(np.asarray(a, np.float64))
    return inv[0, 0] * x + inv[0, 1] * y + inv[0, 2], inv[1, 0] * x + inv[1, 1] * y + inv[1, 2]


def scene_motion(frames: Sequence[np.ndarray], factor: int = 1, mask: np.ndarray | None = None
                 ) -> tuple[np.ndarray, int]:
    """Each frame's similarity transform (2x3, full-resolution px) from the first frame's background.

    ``frames``: uint8 gray (reduced by ``factor``). Returns ``(transforms (n, 2, 3), n_features)``;
    a frame without a stable background gets ``nan``.
    """
    sf = SceneFollower(frames[0], factor, mask)
    out = np.full((len(frames), 2, 3), np.nan)
    out[0] = np.eye(2, 3)
    for i in range(1, len(frames)):
        a = sf.transform(frames[i]) if factor != 1 else sf.transform_reduced(frames[i])
        if a is not None:
            out[i] = a
    return out, sf.n_features
