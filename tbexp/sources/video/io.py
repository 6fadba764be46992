"""Video input: opening, probing, frame timestamps, rotation, luma decoding.

OpenCV's FFmpeg backend decodes H.264, HEVC, MPEG-4 part 2 and MJPEG (whatever its bundled
FFmpeg was built with). Two things are read beyond the pixels:

- **timestamps** — each frame's presentation time (``CAP_PROP_POS_MSEC``, the container's
  pts), so that variable-frame-rate recordings (phones, screen recorders) are timed right;
- **rotation** — the display matrix of the container (``CAP_PROP_ORIENTATION_META``);
  OpenCV applies it (``CAP_PROP_ORIENTATION_AUTO``), so frames arrive upright.

With ``luma=True`` frames are read without colour conversion (``CAP_PROP_CONVERT_RGB = 0``):
for YUV codecs the FFmpeg backend then returns the Y plane itself, which saves the
YUV → BGR conversion (about a third of the decoding CPU). A codec whose frames are not
YUV falls back to BGR → gray.
"""

from __future__ import annotations

import functools
import inspect
import math
import os
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Callable, Iterator, TypeVar

import cv2
import numpy as np

from ..errors import FrameRateError, VideoError

__all__ = [
    "FPS_TOLERANCE",
    "VideoInfo",
    "FrameTiming",
    "open_video",
    "probe_video",
    "header",
    "read_frames",
    "KEEP_BYTES",
    "FramePass",
    "to_gray",
    "frame_timing",
    "resolve_fps",
    "opencv_threads",
    "with_opencv_threads",
]

#: Relative tolerance between a given frame rate and the file's before it is a mismatch.
FPS_TOLERANCE = 1e-3
#: Decoded frames a :class:`FramePass` keeps for a second look (bytes): the detection's 0.6 s of
#: luma at 240 fps up to 960×540 (75 MB), or of 1080p up to 60 fps; a larger look is decoded twice.
KEEP_BYTES = 128 * 2**20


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
    from cv2.utils import logging as cv_logging

    if cv_logging.getLogLevel() == cv_logging.LOG_LEVEL_WARNING:
        cv_logging.setLogLevel(cv_logging.LOG_LEVEL_ERROR)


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


def read_frames(cap: cv2.VideoCapture, info: VideoInfo, tolerance: int = 0, *, times: list | None = None,
                start: int = 0, reuse: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(index, frame)``; append each frame's time (ms) to ``times`` if given.

    ``reuse=True`` decodes every frame into the same array (no allocation per frame): a
    frame is then valid only until the next one is read.
    At the end the count is checked against the header: fewer frames than announced
    (beyond ``tolerance``) is a truncated file, a :class:`VideoError` naming the frame.
    """
    k = start
    frame = None
    while True:
        try:
            ok, frame = cap.read(frame if reuse else None)
        except cv2.error as exc:  # pragma: no cover - decoder crash
            raise VideoError(f"decoding failed: {exc}", path=info.path, frame=k) from exc
        if not ok or frame is None:
            break
        if times is not None:
            times.append(cap.get(cv2.CAP_PROP_POS_MSEC))
        yield k, frame
        k += 1
    if k == 0:
        raise VideoError("no frame could be decoded (not a video, or an unsupported codec)", path=info.path, frame=0)
    if info.n_frames > 0 and k < info.n_frames - tolerance:
        raise VideoError(
            f"truncated video: decoding stopped after {k} of the {info.n_frames} frames the header announces",
            path=info.path,
            frame=k,
        )


class FramePass:
    """One decoding pass over a clip, luma only, whose first frames can be looked at twice.

    ``method="auto"`` first looks at the clip's start to find the bob, then tracks it from
    there. Instead of decoding the start twice, the frames of the first look are kept
    (up to ``keep_bytes``; beyond that :meth:`frames` decodes the clip again from the start)
    and :meth:`frames` replays them before it decodes the rest.

    Parameters
    ----------
    path:
        Video file.
    info:
        Its header (:func:`probe_video`); ``None``: read from this pass's own capture
        (:attr:`info`), which saves opening the file twice.
    threads:
        Decoder threads (``CAP_PROP_N_THREADS``).
    tolerance:
        Frames the decoder may deliver fewer than the header announces (checked at the end
        of :meth:`frames`).
    keep_bytes:
        At most this many bytes of decoded frames are kept.

    Examples
    --------
    >>> fp = FramePass("clip.mp4", probe_video("clip.mp4"))  # doctest: +SKIP
    >>> first = [fp.frame(k) for k in range(10)]  # doctest: +SKIP
    >>> n = sum(1 for _ in fp.frames(0))  # doctest: +SKIP
    """

    def __init__(self, path: str, info: VideoInfo | None = None, threads: int | None = None, tolerance: int = 0, *,
                 keep_bytes: int = KEEP_BYTES):
        self.path, self.threads, self.tolerance = path, threads, tolerance
        self._keep_bytes = keep_bytes
        self._cap: cv2.VideoCapture | None = None
        self._restart()
        assert self._cap is not None
        self.info = header(path, self._cap) if info is None else info

    def _restart(self) -> None:
        """Decode from the clip's start."""
        self.close()
        self.times: list[float] = []
        self._cap = open_video(self.path, self.threads, luma=True)
        self._kept: list[np.ndarray | None] = []
        self._room = self._keep_bytes
        self._overflow = False
        self._n = 0
        self._last: np.ndarray | None = None

    def _decode(self, reuse: bool) -> np.ndarray | None:
        """The next frame (``None`` at the end of the clip)."""
        if self._cap is None:
            return None
        try:
            ok, frame = self._cap.read(self._last if reuse else None)
        except cv2.error as exc:  # pragma: no cover - decoder crash
            raise VideoError(f"decoding failed: {exc}", path=self.path, frame=self._n) from exc
        if not ok or frame is None:
            self.close()
            if self._n == 0:
                raise VideoError("no frame could be decoded (not a video, or an unsupported codec)", path=self.path, frame=0)
            return None
        self.times.append(self._cap.get(cv2.CAP_PROP_POS_MSEC))
        self._n += 1
        self._last = frame
        return frame

    def frame(self, k: int) -> np.ndarray | None:
        """Frame ``k`` of the first look (decoded up to it and kept); ``None`` past the clip's end."""
        if self._overflow and k < self._n - 1:
            self._restart()  # not kept: decode again
        while self._n <= k:
            frame = self._decode(reuse=self._overflow)
            if frame is None:
                return None
            if not self._overflow:
                self._room -= frame.nbytes
                self._overflow = self._room < 0
                if not self._overflow:
                    self._kept.append(frame)
                else:
                    self._kept.clear()
        return self._kept[k] if not self._overflow else self._last if k == self._n - 1 else None

    def frames(self, start: int = 0) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(index, frame)`` from frame ``start`` to the end: the kept frames, then the rest decoded.

        A frame decoded here is valid only until the next one. At the end the count is checked
        against the header (:func:`read_frames`). Frame ``k``'s time (ms) is ``times[k]``.
        """
        if self._overflow and start < self._n:
            self._restart()  # the first look's frames were not all kept: decode again from the start
        self._kept[:start] = [None] * min(start, len(self._kept))  # before the start: not needed again
        for k in range(start, len(self._kept)):
            frame, self._kept[k] = self._kept[k], None  # replayed once: its memory is returned
            yield k, frame
        self._last = None
        while self._n < start and self._decode(reuse=True) is not None:
            pass
        while True:
            frame = self._decode(reuse=True)
            if frame is None:
                break
            yield self._n - 1, frame
        n, want = self._n, self.info.n_frames
        if want > 0 and n < want - self.tolerance:
            raise VideoError(f"truncated video: decoding stopped after {n} of the {want} frames the header announces",
                             path=self.path, frame=n)

    def close(self) -> None:
        """Release the decoder."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def resolve_fps(info: VideoInfo, fps: float | None, confirm_fps: bool) -> float:
    """The capture rate: the file's, or a given one (which must agree unless confirmed)."""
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


@dataclass(frozen=True)
class FrameTiming:
    """The frames' capture times and whether they are uniform.

    Attributes
    ----------
    t:
        Capture time of each frame (s, from 0).
    rate:
        The rate of the uniform grid (Hz): the confirmed/given rate, else the median frame rate.
    variable:
        The timestamps are not uniform (beyond the container's rounding): variable frame rate.
    jitter:
        Largest deviation of a frame interval from the median interval, relative.
    source:
        ``"container"`` (the pts) or ``"rate"`` (index / rate: the container had none).
    """

    t: np.ndarray
    rate: float
    variable: bool
    jitter: float
    source: str


def frame_timing(times_ms: np.ndarray, n: int, rate: float, *, scale: float = 1.0,
                 rounding_ms: float = 1.0) -> FrameTiming:
    """Frame times from the container's timestamps, checked for a variable frame rate.

    Parameters
    ----------
    times_ms:
        ``CAP_PROP_POS_MSEC`` of each frame (ms).
    n:
        Frames.
    rate:
        The nominal rate (Hz): used when the container's times are unusable.
    scale:
        Factor from container time to capture time (``fps_file / fps`` for confirmed
        slow-motion footage).
    rounding_ms:
        Timestamp resolution of the container (Matroska stores ms): deviations within it
        are not a variable rate.

    Examples
    --------
    >>> ft = frame_timing(np.arange(10) * 1000 / 30, 10, 30.0)
    >>> ft.variable, round(ft.rate, 6)
    (False, 30.0)
    """
    tm = np.asarray(times_ms, float)[:n]
    uniform_t = np.arange(n) / rate
    if tm.size != n or n < 3 or not np.all(np.isfinite(tm)) or not np.all(np.diff(tm) > 0):
        return FrameTiming(uniform_t, rate, False, 0.0, "rate")
    t = (tm - tm[0]) * 1e-3 * scale
    dt = np.diff(t)
    med = float(np.median(dt))
    jitter = float(np.max(np.abs(dt - med)) / med)
    # residual against the best uniform grid: rounding of a constant rate stays within it
    k = np.arange(n)
    slope, icpt = np.polyfit(k, t, 1)
    resid = float(np.max(np.abs(t - (slope * k + icpt))))
    variable = resid > 1e-3 * rounding_ms * scale + 1e-9 and jitter > 0.02
    if not variable:
        return FrameTiming(uniform_t, rate, False, jitter, "container")
    return FrameTiming(t, (n - 1) / float(t[-1] - t[0]), True, jitter, "container")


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
