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
from typing import Any

import cv2
import numpy as np

from ._kernels import lk_texture, rescale_to_uint8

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


_LK: dict[str, Any] = {"winSize": (15, 15), "maxLevel": 2, "minEigThreshold": 1e-3,
           "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)}
#: Lucas–Kanade's level-0 test alone: the points it keeps (status 1) are those ``_LK`` does not
#: drop at level 0 for their window or eigenvalue (no pyramid, no iteration).
_LK_LEVEL0: dict[str, Any] = dict(_LK, maxLevel=0, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 0, 0.01))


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


def camera_motion(  # noqa: C901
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
        at = None if bob is None else bob[i]
        if at is None:
            return np.zeros(len(pts), bool)
        return np.hypot(pts[:, 0] - at[0], pts[:, 1] - at[1]) < radius

    def background_corners(i: int) -> np.ndarray | None:
        mask = np.full(gray[i].shape, 255, np.uint8)
        if med is not None:  # the bob in frame i: where it differs from the clip's median
            diff = np.abs(gray[i].astype(np.float32) - med)
            moving = (diff > max(6.0, 6.0 * 1.4826 * float(np.median(diff)))).astype(np.uint8)
            mask[cv2.dilate(moving, np.ones((15, 15), np.uint8)) > 0] = 0
        elif bob is not None and (at := bob[i]) is not None:
            cv2.circle(mask, (int(round(at[0])), int(round(at[1]))), int(np.ceil(radius)), 0, -1)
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
