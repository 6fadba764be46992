"""The bob's pixel trajectory (:class:`AutoTrack`, what :func:`~.track.track_auto` returns)
and the constant-acceleration predictor of its next place (:func:`predict`), shared by the
template track (:mod:`.track`) and the motion-followed one (:mod:`._track_motion`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .detect import Detection
from .io import StreamReport, VideoInfo

__all__ = ["AutoTrack", "predict"]


@dataclass(frozen=True)
class AutoTrack:
    """The bob's pixel trajectory, frame by frame, from :func:`track_auto`.

    Attributes
    ----------
    info:
        The video header.
    frames:
        Frame numbers of the track (from the detection's first frame to the last).
    x_px, y_px:
        Template centre per frame (px, displayed image coordinates); ``nan`` in gaps.
    score:
        Match confidence per frame (normalised cross-correlation peak, 0…1).
    times_ms:
        The container's timestamp of each frame of the track (ms).
    brightness:
        Mean luma of each frame (for the flicker report).
    detection:
        What the background model found.
    factor:
        Working-scale reduction (px per working px).
    template:
        The bob's template (working scale).
    research:
        Frames where the search had to be widened (re-detection).
    stills:
        A few full frames (luma) kept for the contact sheet: frame → image.
    localisation:
        ``"silhouette"`` (each match moved to the bob's silhouette centre) or
        ``"template"`` (the template match itself): the silhouette if its frame-to-frame
        jitter (:func:`~.locate.jitter`) is below :data:`SILHOUETTE_JITTER_RATIO` of the template's;
        ``"motion"``: a small, fast bob among other movers, by its motion (:mod:`._track_motion`).
    camera:
        When the camera moves (:class:`~._track_motion.CameraPath`): each frame's transform
        (2x3, px) from the scene (the static background) to the frame; ``x_px, y_px`` are
        then in the scene's px (the bob about a fixed pivot), ``x_image, y_image`` in the
        frame's. ``None``: a fixed camera.
    stream:
        The decoded frames against the header (:class:`~.io.StreamReport`: frame count,
        rate, repeated frames, one line per finding).
    """

    info: VideoInfo
    frames: np.ndarray
    x_px: np.ndarray
    y_px: np.ndarray
    score: np.ndarray
    times_ms: np.ndarray
    brightness: np.ndarray
    detection: Detection
    factor: int
    template: np.ndarray
    research: np.ndarray
    stills: dict = field(default_factory=dict)
    localisation: str = "template"
    camera: np.ndarray | None = None
    x_image: np.ndarray | None = None
    y_image: np.ndarray | None = None

    @property
    def camera_shift_px(self) -> float:
        """The camera's largest displacement from the scene over the clip (px; 0 if it was not followed)."""
        if self.camera is None or not len(self.camera):
            return 0.0
        return float(np.max(np.hypot(self.camera[:, 0, 2], self.camera[:, 1, 2])))
    stream: StreamReport | None = None

    @property
    def gaps(self) -> list[tuple[int, int]]:
        """``(first, last)`` frame numbers of each run of frames where the bob was not found."""
        bad = ~np.isfinite(self.x_px)
        out, k = [], 0
        while k < bad.size:
            if bad[k]:
                j = k
                while j + 1 < bad.size and bad[j + 1]:
                    j += 1
                out.append((int(self.frames[k]), int(self.frames[j])))
                k = j + 1
            else:
                k += 1
        return out


def predict(hist: list[tuple[int, float, float]], k: int) -> tuple[float, float, float]:
    """Constant-acceleration extrapolation to frame ``k``; also the speed (px/frame)."""
    if len(hist) >= 3 and hist[-1][0] - hist[-3][0] == 2 and k - hist[-1][0] == 1:
        (_, x1, y1), (_, x2, y2), (_, x3, y3) = hist[-1], hist[-2], hist[-3]
        return 3 * x1 - 3 * x2 + x3, 3 * y1 - 3 * y2 + y3, math.hypot(x1 - x2, y1 - y2)
    if len(hist) >= 2:
        (k1, x1, y1), (k2, x2, y2) = hist[-1], hist[-2]
        vx, vy = (x1 - x2) / (k1 - k2), (y1 - y2) / (k1 - k2)
        return x1 + vx * (k - k1), y1 + vy * (k - k1), math.hypot(vx, vy)
    return hist[-1][1], hist[-1][2], 0.0
