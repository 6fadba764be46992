"""Opening a video: the capture, its header, the frame rate, gray frames and OpenCV's threads.

The capture applies the container's rotation (frames arrive upright); ``luma=True`` reads the
Y plane itself (see :mod:`tbexp.sources.video.io`).
"""

from __future__ import annotations

import functools
import inspect
import math
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TypeVar

import cv2
import numpy as np

from ..errors import FrameRateError, VideoError

#: Relative tolerance between a given frame rate and the file's before it is a mismatch.
FPS_TOLERANCE = 1e-3


@dataclass(frozen=True)
class VideoInfo:
    """What the file's header says.

    Attributes
    ----------
    path:
        The file.
    fps:
        Stored frame rate (Hz; ``nan`` if none).
    n_frames:
        Frame count in the header (``-1`` if unknown).
    width, height:
        Frame size as displayed (px; after the rotation metadata).
    rotation:
        Rotation metadata (degrees clockwise, 0/90/180/270) that OpenCV applies.
    codec:
        FourCC of the stream (``""`` if unknown).
    """

    path: str
    fps: float
    n_frames: int
    width: int
    height: int
    rotation: int = 0
    codec: str = ""


def open_video(path: str, threads: int | None = None, *, luma: bool = False) -> cv2.VideoCapture:
    """A ``cv2.VideoCapture`` on ``path`` (rotation applied), or :class:`VideoError`.

    ``luma=True`` asks for the raw Y plane (no colour conversion); ``threads`` sets
    ``CAP_PROP_N_THREADS`` (1 is best when several videos decode in parallel processes).
    """
    if not os.path.exists(path):
        raise VideoError("video file does not exist", path=path)
    if os.path.isdir(path):
        raise VideoError("expected a video file, got a folder", path=path)
    params: list[int] = []
    if threads is not None:
        params += [cv2.CAP_PROP_N_THREADS, int(threads)]
    cap = cv2.VideoCapture(path, cv2.CAP_ANY, params) if params else cv2.VideoCapture(path)
    if not cap.isOpened():
        cap.release()
        raise VideoError("not a video OpenCV can open (unknown container or codec, or a damaged file)", path=path)
    if luma:
        _quiet_raw_plane_warning()
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    return cap


def _quiet_raw_plane_warning() -> None:
    """Keep OpenCV's FFmpeg backend from warning that the raw Y plane is "treated as 8UC1".

    That plane is what ``luma=True`` asks for, but the backend says so once per process on
    stderr ("Unknown/unsupported picture format: yuv420p"), which reads like a fault. Its
    log level is lowered from the default (warnings) to errors, unless the user chose a
    level with ``OPENCV_LOG_LEVEL``.
    """
    if os.environ.get("OPENCV_LOG_LEVEL"):
        return
    try:
        from cv2.utils import logging as cv_logging

        get_level, set_level = cv_logging.getLogLevel, cv_logging.setLogLevel
        warning, error = cv_logging.LOG_LEVEL_WARNING, cv_logging.LOG_LEVEL_ERROR
    except ImportError:  # OpenCV before 4.9: the same calls on cv2 itself, levels 3 (warning) and 2 (error)
        get_level, set_level, warning, error = cv2.getLogLevel, cv2.setLogLevel, 3, 2  # type: ignore[attr-defined]
    if get_level() == warning:
        set_level(error)


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """The header of a video: frame rate, frame count, size, rotation, codec.

    Raises
    ------
    VideoError
        The file does not exist or is not a video.

    Examples
    --------
    >>> probe_video("clip.mp4").fps  # doctest: +SKIP
    240.0
    """
    path = os.fspath(path)
    cap = open_video(path)
    try:
        return header(path, cap)
    finally:
        cap.release()


def header(path: str, cap: cv2.VideoCapture) -> VideoInfo:
    """:func:`probe_video` of a capture already open on ``path`` (before its first frame is read)."""
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    n = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
    w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    rot = int(round(cap.get(cv2.CAP_PROP_ORIENTATION_META))) % 360
    cc = int(cap.get(cv2.CAP_PROP_FOURCC))
    if not (fps > 0 and math.isfinite(fps)):
        fps = float("nan")
    codec = "".join(chr((cc >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00 ") if cc > 0 else ""
    return VideoInfo(path, fps, n if n > 0 else -1, w, h, rot if rot in (0, 90, 180, 270) else 0, codec)


def to_gray(frame: np.ndarray) -> np.ndarray:
    """A 2-D gray view of a decoded frame (BGR → gray; 2-D frames as they are)."""
    if frame.ndim == 2:
        return frame
    if frame.shape[2] == 1:
        return frame[:, :, 0]
    return cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)



def resolve_fps(info: VideoInfo, fps: float | None, confirm_fps: bool, found: float | None = None) -> float:
    """The capture rate: the file's, or a given one (which must agree unless confirmed).

    ``found``: the rate of the decoded frames (:attr:`StreamReport.content_fps`), which
    stands for the file's when given (a header's rate can be wrong).
    """
    if found is not None and math.isfinite(found) and found > 0:
        info = VideoInfo(info.path, float(found), info.n_frames, info.width, info.height, info.rotation, info.codec)
    if fps is None:
        if not math.isfinite(info.fps):
            raise FrameRateError("the file stores no frame rate: give fps=", path=info.path)
        return info.fps
    fps = float(fps)
    if not (fps > 0 and math.isfinite(fps)):
        raise FrameRateError(f"fps must be positive, got {fps!r}", path=info.path)
    if math.isfinite(info.fps) and abs(fps - info.fps) > FPS_TOLERANCE * info.fps and not confirm_fps:
        raise FrameRateError(
            f"the configured frame rate {fps:g} Hz disagrees with the file's {info.fps:g} Hz; "
            "if the camera captured at the configured rate (e.g. slow-motion footage stored at a "
            "playback rate), set confirm_fps=True",
            path=info.path,
        )
    return fps


@contextmanager
def opencv_threads(n: int | None) -> Iterator[None]:
    """OpenCV's worker threads (``cv2.setNumThreads``) set to ``n`` inside the block, restored after it.

    The tracker's per-frame work is many small operations on a window around the bob; OpenCV
    spreads some of them over its thread pool, whose threads then spin between calls: on a
    2-core machine that costs about a third more CPU than one thread (measured in
    ``benchmarks/bench_video.py``) and gains no wall time. ``None`` leaves OpenCV's setting.
    The setting is process-wide: tracking clips in parallel threads of one process sees the
    last one set (parallel processes are not affected).
    """
    if n is None:
        yield
        return
    old = cv2.getNumThreads()
    cv2.setNumThreads(int(n))
    try:
        yield
    finally:
        cv2.setNumThreads(old)


_F = TypeVar("_F", bound=Callable)


def with_opencv_threads(fn: _F) -> _F:
    """Run ``fn`` inside :func:`opencv_threads` of its own ``cv_threads`` keyword (default from its signature)."""
    sig = inspect.signature(fn)
    default = sig.parameters["cv_threads"].default

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with opencv_threads(kwargs.get("cv_threads", default)):
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]
