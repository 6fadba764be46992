"""Does the camera move? The background's own motion, from tracked corner features.

A pendulum is measured against a fixed camera: a camera that pans, drifts or is held in the
hand moves every pixel of the background, and the tracker would read that motion as the
bob's. A slow pan of a soft, defocused background changes few pixels by much, so frame
differencing alone does not see it. Here the background's corners (Shi–Tomasi features
away from the moving bob) are followed from the first frame to later ones with pyramidal
Lucas–Kanade optical flow; their median displacement is the camera's motion. The bob covers
a minority of the features, so the median ignores it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from ._motion import rescale_to_uint8

__all__ = ["CameraMotion", "camera_motion"]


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
        pts = cv2.goodFeaturesToTrack(gray[i], max_features, 0.01, 8, mask=mask)
        return None if pts is None else pts.reshape(-1, 2)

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
