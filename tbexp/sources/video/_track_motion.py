"""Small, fast, motion-blurred bobs: followed by their motion against the background, not by a template.

A bob of a few px that moves several times its own size between frames (a 15 px steel ball
at 25 fps) is a streak in each frame; a template cut from one frame matches the streak's end,
or the background's edges it crosses. Here each frame is reduced and brightness-normalised as
in the detection look (:func:`~.look.normalise_brightness`), its difference from the look's
median background thresholded (6 noise σ) and opened near the predicted place; of the
blobs there, the one nearest to the prediction and to the mover's arc (its pivot and arm
from :mod:`._movers`) is the bob, and its difference-weighted centre, the middle of the
streak, is the bob's place at mid-exposure: the track follows the arc.

It is used when several objects move and the chosen one is small and fast
(:func:`wants_motion`); the lab clips' path (one bob, the template and silhouette) is
unchanged.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ._trajectory import AutoTrack, predict
from .look import normalise_brightness
from .match import reduce_block

__all__ = ["CAMERA_FOLLOW_PX", "CameraPath", "SMALL_BOB_PX", "FAST_FRACTION", "wants_motion", "track_by_motion"]

#: The camera is followed through the clip when the detection's look saw it move this far (px).
CAMERA_FOLLOW_PX = 1.0


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img, 0, 255).astype(np.uint8)


class CameraPath:
    """The camera's motion through the clip, frame by frame, against the look's median background (the scene).

    The background's corners (:class:`~.camera.SceneFollower`) are found in the median
    background (the static scene, without the movers) and followed into each frame, reduced
    and normalised as in the look. A frame without a stable background keeps the last
    transform. :meth:`scene` maps a track's px into the scene's.
    """

    def __init__(self, det):
        from .camera import SceneFollower

        self.f = det.factor
        self.follower = SceneFollower(_u8(det.background), 1)
        self.reduced: list[np.ndarray] = []
        self.lost = 0
        self._last = np.eye(2, 3)

    @staticmethod
    def wanted(det) -> bool:
        """The look measured the camera and saw it move (:data:`CAMERA_FOLLOW_PX`)."""
        return bool(det.camera_measured) and det.camera_shift_px >= CAMERA_FOLLOW_PX

    def step(self, luma: np.ndarray | None = None, red: np.ndarray | None = None) -> np.ndarray:
        """This frame's transform (scene to frame, reduced px), from its luma or its reduced, normalised frame."""
        if red is None:
            if luma is None:
                raise ValueError("CameraPath.step needs the frame's luma or its reduced, normalised frame")
            red = normalise_brightness(reduce_block(luma, self.f))
        a = self.follower.transform_reduced(_u8(red))
        if a is None:
            self.lost += 1
            a = self._last
        self._last = a
        self.reduced.append(a)
        return a

    @property
    def transforms(self) -> np.ndarray:
        """``(n, 2, 3)``: each frame's transform from the scene (full-resolution px)."""
        from .camera import to_full_resolution

        return np.array([to_full_resolution(a, self.f) for a in self.reduced]).reshape(-1, 2, 3)

    def scene(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The track's px (one point a frame) in the scene's px."""
        from .camera import invert_points

        xs, ys = np.array(x, float), np.array(y, float)
        for k, a in enumerate(self.transforms):
            xs[k], ys[k] = invert_points(a, xs[k], ys[k])
        return xs, ys


#: A bob below this diameter (px, full resolution)...
SMALL_BOB_PX = 30.0
#: ... that moves more than this fraction of its diameter a frame (at its fastest, median of the
#: look's fastest quarter) is tracked by its motion.
FAST_FRACTION = 1.0


def _fastest(positions) -> float:
    """The mover's speed at its fastest (px a frame): the median of the quickest quarter of its steps."""
    p = np.asarray(positions, float)
    if len(p) < 3:
        return 0.0
    d = np.hypot(np.diff(p[:, 1]), np.diff(p[:, 2])) / np.maximum(np.diff(p[:, 0]), 1)
    d = np.sort(d)
    return float(np.median(d[-max(1, len(d) // 4):]))


def _bob_in(diff: np.ndarray, thr: float, corner, f: int, pred, pivot, arm: float, reach: float):
    """The bob's streak in a window's difference from the background: ``(x, y, confidence)`` (full-resolution px) or ``None``.

    The streak is where the difference is at least half the window's peak (a thread or a
    rod moves with the bob, fainter; so does the bob's blur at its ends); of its blobs, the
    one nearest the prediction and the arc (``pivot``, ``arm``; ``nan``: no arc), within
    ``reach`` of the prediction. Its centre is weighted by the difference above the half
    peak. The confidence is its share of the window's strong motion.
    """
    peak = float(diff.max())
    if peak <= thr:
        return None
    level = max(thr, 0.5 * peak)
    core = (diff > level).astype(np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(core, connectivity=8)
    weight = np.where(core > 0, diff - np.float32(level), np.float32(0))
    total = float(weight.sum())
    best = None
    for j in range(1, n):
        mom = cv2.moments(np.where(lab == j, weight, np.float32(0)))
        if mom["m00"] <= 0:
            continue
        cx = (mom["m10"] / mom["m00"] + corner[0]) * f + 0.5 * (f - 1)
        cy = (mom["m01"] / mom["m00"] + corner[1]) * f + 0.5 * (f - 1)
        d = math.hypot(cx - pred[0], cy - pred[1])
        cost = d + (abs(math.hypot(cx - pivot[0], cy - pivot[1]) - arm) if math.isfinite(arm) else 0.0)
        if d <= reach and (best is None or cost < best[0]):
            best = (cost, cx, cy, float(mom["m00"]))
    if best is None:
        return None
    return best[1], best[2], best[3] / total if total > 0 else 1.0


def wants_motion(det) -> bool:
    """The chosen mover of several is small and fast (a blurred streak): tracked by its motion."""
    if not det.candidates or det.chosen < 1:
        return False
    return det.size < SMALL_BOB_PX and _fastest(det.positions) > FAST_FRACTION * det.size


def track_by_motion(fp, det, n_stills: int = 4):
    """Follow the bob by its difference from the look's median background (see the module); returns an :class:`~._trajectory.AutoTrack`."""
    from ._track_start import as_luma

    info = fp.info
    f = det.factor
    bg = det.background
    h, w = bg.shape
    mover = det.candidates[det.chosen - 1]
    pivot = np.array(mover.pivot, float)
    arm = mover.arm if mover.is_pendulum and math.isfinite(mover.arm) else math.nan
    size_r = det.size / f
    n_total = info.n_frames if info.n_frames > 0 else det.frame + 1
    keep = {int(round(v)) for v in np.linspace(det.frame, max(det.frame, n_total - 1), max(1, n_stills))}
    frames, xs, ys, sc, tms, bright = [], [], [], [], [], []
    stills: dict[int, np.ndarray] = {}
    hist: list[tuple[int, float, float]] = []  # the last places (full-resolution px)
    v_fast = _fastest(det.positions)
    thr = None
    err = 0.0
    cam = CameraPath(det) if CameraPath.wanted(det) else None
    template = None
    try:
        for k, frame in fp.frames(det.frame):
            luma = as_luma(frame)
            red = normalise_brightness(reduce_block(luma, f))
            if red.shape != bg.shape:
                red = red[:h, :w]
            if cam is not None:  # the frame in the scene's px: the bob is found there
                a = cam.step(red=red)
                red = cv2.warpAffine(red, a, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                     borderMode=cv2.BORDER_REPLICATE)
            if thr is None:
                noise = np.abs(red[::2, ::2] - bg[::2, ::2])
                thr = max(6.0 * 1.4826 * float(np.median(noise)), 6.0)
            px, py, speed = predict(hist, k) if hist else (det.x, det.y, v_fast)
            if len(hist) < 3:  # no velocity yet: the mover's fastest motion bounds the search
                speed = max(speed, v_fast)
            rx, ry = (px - 0.5 * (f - 1)) / f, (py - 0.5 * (f - 1)) / f
            rad = 2.0 * size_r + 1.5 * speed / f + 3.0 * err / f + 2.0
            x0, y0 = max(0, int(rx - rad)), max(0, int(ry - rad))
            x1, y1 = min(w, int(rx + rad) + 2), min(h, int(ry + rad) + 2)
            got = None
            if x1 - x0 >= 3 and y1 - y0 >= 3:
                diff = np.abs(red[y0:y1, x0:x1] - bg[y0:y1, x0:x1])
                got = _bob_in(diff, thr, (x0, y0), f, (px, py), pivot, arm, rad * f)
            frames.append(k)
            tms.append(fp.times[k])
            bright.append(float(luma[:: max(1, luma.shape[0] // 16)].mean()))
            if got is not None:
                if len(hist) > 1:
                    e = math.hypot(got[0] - px, got[1] - py)
                    err = 0.7 * err + 0.3 * e
                hist.append((k, got[0], got[1]))
                del hist[:-3]
                xs.append(got[0])
                ys.append(got[1])
                sc.append(got[2])
                if template is None:
                    cx, cy, r = int(round(rx)), int(round(ry)), int(math.ceil(size_r))
                    template = red[max(0, cy - r) : cy + r + 1, max(0, cx - r) : cx + r + 1].copy()
            else:
                xs.append(np.nan)
                ys.append(np.nan)
                sc.append(0.0)
            if k in keep:
                stills[k] = luma.copy()
    finally:
        fp.close()
    x, y = np.asarray(xs), np.asarray(ys)
    camera = xi = yi = None
    if cam is not None:  # found in the scene's px: the image's are the camera's transform of them
        camera = cam.transforms
        xi = camera[:, 0, 0] * x + camera[:, 0, 1] * y + camera[:, 0, 2]
        yi = camera[:, 1, 0] * x + camera[:, 1, 1] * y + camera[:, 1, 2]
    return AutoTrack(camera=camera, x_image=xi, y_image=yi,
        info=info, frames=np.asarray(frames), x_px=x, y_px=y, score=np.asarray(sc), times_ms=np.asarray(tms),
        brightness=np.asarray(bright), detection=det, factor=f,
        template=template if template is not None else np.zeros((1, 1), np.float32),
        research=np.zeros(0, int), stills=stills, localisation="motion", stream=fp.stream,
    )
