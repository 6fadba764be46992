"""Video input: opening, probing, frame timestamps, rotation, luma decoding.

OpenCV's FFmpeg backend decodes H.264, HEVC, MPEG-4 part 2 and MJPEG (whatever its bundled
FFmpeg was built with). Two things are read beyond the pixels:

- **timestamps** — each frame's presentation time (``CAP_PROP_POS_MSEC``, the container's
  pts), so that variable-frame-rate recordings (phones, screen recorders) are timed right;
- **rotation** — the display matrix of the container (``CAP_PROP_ORIENTATION_META``);
  OpenCV applies it (``CAP_PROP_ORIENTATION_AUTO``), so frames arrive upright.

The decoded frames and their timestamps are the truth, not the header
(:func:`stream_report`): a short tail, an edit list's pre-roll, a wrong frame count or rate
and frames repeated in a regular pattern (25p carried in 50p) are each found, handled and
reported in one line; only a clip whose decoding stops early is refused.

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
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TypeVar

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
    "StreamReport",
    "RepeatPattern",
    "stream_report",
    "check_frame_count",
    "repeated_frames",
    "TAIL_FRACTION",
    "inspect_stream",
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
    try:
        from cv2.utils import logging as cv_logging

        get_level, set_level = cv_logging.getLogLevel, cv_logging.setLogLevel
        warning, error = cv_logging.LOG_LEVEL_WARNING, cv_logging.LOG_LEVEL_ERROR
    except ImportError:  # OpenCV before 4.9: the same calls on cv2 itself, levels 3 (warning) and 2 (error)
        get_level, set_level, warning, error = cv2.getLogLevel, cv2.setLogLevel, 3, 2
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


def read_frames(cap: cv2.VideoCapture, info: VideoInfo, tolerance: int = 0, *, times: list | None = None,
                start: int = 0, reuse: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(index, frame)``; append each frame's time (ms) to ``times`` if given.

    ``reuse=True`` decodes every frame into the same array (no allocation per frame): a
    frame is then valid only until the next one is read.
    At the end the count is checked against the header (:func:`check_frame_count`): a
    clip cut short is a :class:`VideoError` naming the frame.
    """
    k = start
    frame = None
    stamps = [] if times is None else times
    while True:
        try:
            ok, frame = cap.read(frame if reuse else None)
        except cv2.error as exc:  # pragma: no cover - decoder crash
            raise VideoError(f"decoding failed: {exc}", path=info.path, frame=k) from exc
        if not ok or frame is None:
            break
        stamps.append(cap.get(cv2.CAP_PROP_POS_MSEC))
        yield k, frame
        k += 1
    check_frame_count(info.path, info, k, tolerance, stamps[-k:] if k else None)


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
        of :meth:`frames`, :func:`check_frame_count`; a short tail is accepted anyway).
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
        self.pattern: RepeatPattern | None = None  # repeated frames, found in the first PRIME_FRAMES
        self._primed = False
        self._restart()
        assert self._cap is not None
        self.info = header(path, self._cap) if info is None else info

    def _restart(self) -> None:
        """Decode from the clip's start."""
        self.close()
        self.times: list[float] = []  # per delivered frame (repeats dropped)
        self.raw_times: list[float] = []  # per decoded frame
        self.raw_index: list[int] = []  # the decoded frame number of each delivered frame
        self.changes: list[float] = []  # each delivered frame's change from the decoded frame before it
        self.repeats = 0
        self._raw = 0
        self._sample: np.ndarray | None = None
        self._step = 0
        self._measure = not self._primed or self.pattern is not None
        self.stream: StreamReport | None = None
        self._cap = open_video(self.path, self.threads, luma=True)
        self._kept: list[np.ndarray | None] = []
        self._room = self._keep_bytes
        self._overflow = False
        self._n = 0
        self._last: np.ndarray | None = None

    def _decode(self, reuse: bool) -> np.ndarray | None:
        """The next frame that is not a repeat of the one before it (``None`` at the end of the clip)."""
        pattern = self.pattern
        while self._cap is not None:
            try:
                ok, frame = self._cap.read(self._last if reuse else None)
            except cv2.error as exc:  # pragma: no cover - decoder crash
                raise VideoError(f"decoding failed: {exc}", path=self.path, frame=self._raw) from exc
            if not ok or frame is None:
                self.close()
                if self._raw == 0:
                    raise VideoError("no frame could be decoded (not a video, or an unsupported codec)", path=self.path, frame=0)
                return None
            t = self._cap.get(cv2.CAP_PROP_POS_MSEC)
            self.raw_times.append(t)
            change = self._change(frame)
            raw, self._raw = self._raw, self._raw + 1
            if pattern is not None and raw % pattern.repeat != pattern.phase and change < pattern.threshold:
                self.repeats += 1
                if reuse:
                    self._last = frame
                continue
            self.times.append(t)
            self.raw_index.append(raw)
            self.changes.append(change)
            self._n += 1
            self._last = frame
            return frame
        return None

    def _change(self, frame: np.ndarray) -> float:
        """The frame's change from the decoded frame before it (:func:`frame_change`); ``nan`` when not measured."""
        if not self._measure:
            return math.nan
        if not self._step:
            self._step = change_grid(frame.shape)
        s = frame_sample(frame, self._step)
        change = math.nan if self._sample is None else frame_change(s, self._sample)
        self._sample = s
        return change

    def _prime(self) -> None:
        """Decode (and keep) the first :data:`PRIME_FRAMES` (as many as are kept, at least
        :data:`PRIME_MIN_FRAMES`) and look in them for repeated frames.

        With a :class:`RepeatPattern`, the repeats among them are dropped (or, if they were
        not all kept, the clip is decoded again, dropping them), and so are those that follow.
        Without one, the frames' changes are no longer measured.
        """
        if self._primed:
            return
        # as many as the budget keeps (a frame not kept is decoded twice), at least enough to tell a 4-frame cycle
        fit = self._keep_bytes // max(1, self.info.width * self.info.height)
        self._fill(max(PRIME_MIN_FRAMES, min(PRIME_FRAMES, fit)) - 1)
        self._primed = True
        pattern = repeated_frames(np.asarray(self.changes))
        if pattern is None:
            self._measure, self._sample = False, None
            return
        self.pattern = pattern
        if self._overflow:
            self._restart()
            return
        keep = ~repeat_mask(np.asarray(self.changes), pattern)
        self._kept = [f for f, ok in zip(self._kept, keep, strict=True) if ok]
        self.times = [v for v, ok in zip(self.times, keep, strict=True) if ok]
        self.raw_index = [v for v, ok in zip(self.raw_index, keep, strict=True) if ok]
        self.changes = [v for v, ok in zip(self.changes, keep, strict=True) if ok]
        self.repeats = int((~keep).sum())
        self._n = len(self._kept)
        self._room = self._keep_bytes - sum(f.nbytes for f in self._kept if f is not None)

    def _fill(self, k: int) -> None:
        """Decode up to frame ``k`` and keep the frames (until :attr:`keep_bytes` overflow)."""
        while self._n <= k:
            frame = self._decode(reuse=self._overflow)
            if frame is None:
                return
            if not self._overflow:
                self._room -= frame.nbytes
                self._overflow = self._room < 0
                if not self._overflow:
                    self._kept.append(frame)
                else:
                    self._kept.clear()

    def frame(self, k: int) -> np.ndarray | None:
        """Frame ``k`` of the first look (decoded up to it and kept); ``None`` past the clip's end."""
        self._prime()
        if self._overflow and k < self._n - 1:
            self._restart()  # not kept: decode again
        self._fill(k)
        if self._n <= k:
            return None
        return self._kept[k] if not self._overflow else self._last if k == self._n - 1 else None

    def frames(self, start: int = 0) -> Iterator[tuple[int, np.ndarray]]:
        """Yield ``(index, frame)`` from frame ``start`` to the end: the kept frames, then the rest decoded.

        A frame decoded here is valid only until the next one. Frames that repeat the one
        before them in a regular pattern (:attr:`pattern`) are not delivered: the indices count
        the delivered frames, ``raw_index[k]`` is frame ``k``'s number in the file. At the end
        the decoded frames are checked against the header (:func:`stream_report`, kept in
        :attr:`stream`; a clip cut short is a :class:`VideoError`). Frame ``k``'s time (ms) is
        ``times[k]``.
        """
        self._prime()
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
        self.stream = stream_report(self.path, self.info, self.raw_times, self.times, self.pattern, self.repeats,
                                    self.raw_index, self.tolerance)

    def close(self) -> None:
        """Release the decoder."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None


#: A clip may decode up to this fraction of the header's frame count fewer (at least
#: :data:`TAIL_FRAMES`) and still be tracked: phones announce a frame or two more than they write.
TAIL_FRACTION = 0.1
TAIL_FRAMES = 5
#: Consecutive frames whose mean absolute difference (on a grid of about this many samples) is
#: far below the others' are repeats (25p carried in 50p, 30p in 60p): the first
#: :data:`PRIME_FRAMES` frames are looked at for a regular pattern; without one, no more are computed.
CHANGE_SAMPLES = 65536
PRIME_FRAMES = 48
#: Fewer are looked at when the :class:`FramePass` cannot keep 48 (frames above 1080p), not fewer than this (8 of each phase of a 4-frame cycle).
PRIME_MIN_FRAMES = 36
#: A repeat's change is below this fraction of a new frame's (median against median).
REPEAT_RATIO = 0.2
#: Largest repeat count looked for (each content frame carried in 2…4 container frames).
MAX_REPEAT = 4


def change_grid(shape: tuple[int, ...]) -> int:
    """The sampling step (px) of :func:`frame_change`'s grid for frames of this shape."""
    return max(1, int(math.ceil(math.sqrt(shape[0] * shape[1] / CHANGE_SAMPLES))))


def frame_sample(luma: np.ndarray, step: int) -> np.ndarray:
    """A contiguous copy of every ``step``-th pixel of a luma frame (for :func:`frame_change`)."""
    return np.ascontiguousarray(luma[::step, ::step])


def frame_change(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference (gray levels) of two frame samples."""
    return float(cv2.mean(cv2.absdiff(a, b))[0])


@dataclass(frozen=True)
class RepeatPattern:
    """Repeated frames in a regular pattern: each content frame carried in ``repeat`` container frames.

    Attributes
    ----------
    repeat:
        Container frames per content frame (2: 25p in 50p, 30p in 60p).
    phase:
        The frames ``k`` with ``k % repeat == phase`` carry new content; the others repeat it.
    ratio:
        Median change of a repeat over the median change of a new frame.
    threshold:
        A frame in the repeat phase changing less than this (gray levels) is a repeat.
    """

    repeat: int
    phase: int
    ratio: float
    threshold: float = 0.0


def repeated_frames(changes: np.ndarray) -> RepeatPattern | None:
    """The regular pattern of repeated frames in a clip's frame-to-frame changes (``None`` if there is none).

    ``changes[k]`` is the change from frame ``k - 1`` to frame ``k`` (``nan`` where not
    measured). A pattern with ``repeat`` container frames per content frame is found when,
    for one phase, the frames that should repeat change by less than :data:`REPEAT_RATIO` of
    the frames that should be new, and at least 90 % of each group lies on its side of the
    threshold between them.

    Examples
    --------
    >>> d = np.tile([5.0, 0.1], 50)  # every second frame repeats the one before it
    >>> repeated_frames(d)
    RepeatPattern(repeat=2, phase=0, ratio=0.02, threshold=0.7071067811865476)
    >>> repeated_frames(np.full(100, 5.0)) is None
    True
    """
    d = np.asarray(changes, float)
    k = np.arange(d.size)
    ok = np.isfinite(d)
    best: RepeatPattern | None = None
    for rep in range(2, MAX_REPEAT + 1):
        for phase in range(rep):
            new = ok & (k % rep == phase)
            old = ok & (k % rep != phase)
            if new.sum() < 8 or old.sum() < 8:
                continue
            hi, lo = float(np.median(d[new])), float(np.median(d[old]))
            if not hi > 0:
                continue
            ratio = lo / hi
            if ratio >= REPEAT_RATIO:
                continue
            thr = math.sqrt(max(lo, 1e-3 * hi) * hi)
            if np.mean(d[new] > thr) < 0.9 or np.mean(d[old] < thr) < 0.9:
                continue
            if best is None or ratio < best.ratio:
                best = RepeatPattern(rep, phase, round(ratio, 4), thr)
    return best


def repeat_mask(changes: np.ndarray, pattern: RepeatPattern | None) -> np.ndarray:
    """Per frame: it repeats the frame before it (in the pattern's repeat phase, changed less than its threshold)."""
    d = np.asarray(changes, float)
    if pattern is None:
        return np.zeros(d.size, bool)
    k = np.arange(d.size)
    return np.isfinite(d) & (k % pattern.repeat != pattern.phase) & (d < pattern.threshold)


def stream_packets(path: str) -> tuple[int, int, float] | None:
    """``(packets, discarded, duration)`` of the video stream, read without decoding (PyAV); ``None`` if PyAV cannot tell.

    Discarded packets are the pre-roll an edit list cuts (before the clip's start): the
    header's frame count includes them, the decoder does not deliver them. ``duration``
    (s, ``nan`` if none) is the container's.
    """
    try:
        import av
    except ImportError:  # pragma: no cover - PyAV is a dependency
        return None
    n = disc = 0
    dur = math.nan
    try:
        with av.open(path) as c:
            if not c.streams.video:
                return None
            if c.duration:
                dur = c.duration / 1e6  # AV_TIME_BASE
            for pk in c.demux(c.streams.video[0]):
                if pk.size == 0:
                    continue
                n += 1
                disc += bool(pk.is_discard)
    except (av.error.FFmpegError, OSError):
        return None if n == 0 else (n, disc, dur)
    return n, disc, dur


@dataclass(frozen=True)
class StreamReport:
    """What the decoded frames say about a clip, against its header (:func:`stream_report`).

    The decoded frames and their timestamps are the truth; each disagreement with the header
    is one line of :attr:`findings`: what was found, and what tbexp did about it.

    Attributes
    ----------
    header_fps, header_frames:
        What the header claims (``nan`` / ``-1`` if nothing).
    frames:
        Frames decoded.
    fps:
        The decoded frames' rate (Hz): the header's if a grid at that rate places every
        timestamp within half a frame interval (or if the timestamps are unusable or not
        uniform), else the timestamps' own (the slope of a line through them).
    content_fps:
        The rate of new content: ``fps / repeat`` when frames repeat in a regular pattern.
    pattern:
        The :class:`RepeatPattern`, or ``None``.
    repeats:
        Decoded frames dropped as repeats of the one before them.
    raw_index:
        Each delivered frame's number among the decoded frames.
    findings:
        One line per finding.
    """

    header_fps: float
    header_frames: int
    frames: int
    fps: float
    content_fps: float
    pattern: RepeatPattern | None
    repeats: int
    raw_index: np.ndarray
    findings: tuple[str, ...]


def check_frame_count(path: str, info: VideoInfo, n: int, tolerance: int = 0, times_ms=None) -> list[str]:
    """The findings about the decoded frame count ``n`` against the header; :class:`VideoError` if the clip is cut short.

    A few frames short (up to :data:`TAIL_FRACTION` of the header, at least
    :data:`TAIL_FRAMES` or ``tolerance``) is a short tail: accepted and reported. More
    missing is explained by the stream (:func:`stream_packets`): pre-roll that an edit list
    cuts, or a wrong count in a header whose duration the decoded frames' timestamps
    (``times_ms``) do cover. Otherwise decoding stopped early: the file is cut or damaged,
    an error naming the frame.
    """
    want = info.n_frames
    if n == 0:
        raise VideoError("no frame could be decoded (not a video, or an unsupported codec)", path=path, frame=0)
    if want <= 0:
        return []
    if n > want + 1:  # a count from duration × rate may round one short
        return [f"the header announces {want} frames, {n} decode: all {n} tracked"]
    short = want - n
    if short <= 0:
        return []
    tail = [f"short tail: the header announces {want} frames, {n} decode ({short} missing at the end): "
            f"the {n} decoded frames tracked"]
    if short <= max(tolerance, TAIL_FRAMES):
        return tail
    packets = stream_packets(path)
    if packets is not None:
        n_pk, disc, dur = packets
        if disc and n >= n_pk - disc - max(TAIL_FRAMES, 0.01 * n_pk):
            return [f"edit list: the header counts {want} frames, {disc} of them pre-roll before the clip's start "
                    f"that the edit list cuts; the {n} decoded frames tracked"]
    if short <= TAIL_FRACTION * want:
        return tail
    if packets is not None:
        got = None if times_ms is None else decoded_rate(times_ms)
        if got is not None and math.isfinite(dur) and dur > 0 and math.isfinite(info.fps):
            # the count is the container's duration × a wrong rate, and the frames cover that duration
            span = (float(times_ms[-1]) - float(times_ms[0]) + got[1]) * 1e-3
            if abs(want - dur * info.fps) <= max(2.0, 0.01 * want) and span >= (1.0 - 0.5 * TAIL_FRACTION) * dur:
                return [f"wrong frame count: the header announces {want} frames ({dur:.3f} s at its {info.fps:.4g} fps), "
                        f"{n} decode and cover those {dur:.3f} s: the {n} decoded frames tracked"]
    raise VideoError(
        f"truncated video: decoding stopped after {n} of the {want} frames the header announces "
        f"({100 * n / want:.0f} %; the file is cut or damaged): re-encode what decodes "
        "(ffmpeg -i IN -c:v libx264 OUT.mp4) to track those frames", path=path, frame=n)


def decoded_rate(times_ms: np.ndarray) -> tuple[float, float, float] | None:
    """The decoded frames' timestamps (ms): their rate (Hz, the slope of a line through them), median interval (ms) and largest distance from that line (ms).

    ``None`` if they are unusable (fewer than 3, not finite or not increasing).
    """
    tm = np.asarray(times_ms, float)
    if tm.size < 3 or not np.all(np.isfinite(tm)) or not np.all(np.diff(tm) > 0):
        return None
    k = np.arange(tm.size)
    slope, icpt = np.polyfit(k, tm, 1)
    resid = float(np.max(np.abs(tm - (slope * k + icpt))))
    return (1000.0 / float(slope) if slope > 0 else float("nan")), float(np.median(np.diff(tm))), resid


def _off_grid(times_ms: np.ndarray, fps: float) -> float:
    """The largest distance (ms) of the timestamps from the best-placed grid at ``fps``."""
    grid = np.arange(times_ms.size) * (1000.0 / fps)
    d = times_ms - grid
    return float(np.max(np.abs(d - 0.5 * (d.max() + d.min()))))


def stream_report(path: str, info: VideoInfo, raw_times_ms, times_ms=None, pattern: RepeatPattern | None = None,
                  repeats: int = 0, raw_index=None, tolerance: int = 0) -> StreamReport:
    """The decoded frames against the header: frame count, rate, repeated frames (see :class:`StreamReport`).

    ``raw_times_ms``: each decoded frame's timestamp (ms); ``times_ms``, ``raw_index``: those of
    the frames kept (``None``: all); ``pattern``, ``repeats``: the repeated frames dropped.
    Raises :class:`VideoError` when the frames are unusable (:func:`check_frame_count`).

    Examples
    --------
    >>> info = VideoInfo("clip.mp4", 31.47, 400, 1280, 720)
    >>> rep = stream_report("clip.mp4", info, np.arange(400) * 40.0)
    >>> round(rep.fps, 6), rep.findings[0][:46]
    (25.0, 'wrong frame rate: the header claims 31.47 fps,')
    """
    tm = np.asarray(raw_times_ms, float)
    n = tm.size
    findings = check_frame_count(path, info, n, tolerance, tm)
    got = decoded_rate(tm)
    fps = info.fps
    if got is None:
        if n >= 3:
            findings.append("the decoded frames' timestamps are not increasing: timed by the header's frame rate")
    elif got[2] > 0.5 * got[1]:  # not a uniform grid: a variable frame rate, timed frame by frame (frame_timing)
        if not math.isfinite(info.fps):
            fps = got[0]
            findings.append(f"no frame rate in the header, and the timestamps are not uniform: timed by them "
                            f"(a variable frame rate, {fps:.4g} fps on average)")
    elif not math.isfinite(info.fps) or _off_grid(tm, info.fps) > 0.5 * got[1]:
        fps = got[0]
        claim = f"claims {info.fps:.4g} fps" if math.isfinite(info.fps) else "stores no frame rate"
        findings.append(f"wrong frame rate: the header {claim}, the decoded frames' timestamps run at {fps:.4g} fps "
                        f"({got[1]:.4g} ms apart): timed by the timestamps")
    content = fps
    if pattern is not None:
        content = fps / pattern.repeat
        findings.append(f"repeated frames: every new frame is carried {pattern.repeat} times ({content:.4g}p in "
                        f"{fps:.4g}p; {repeats} repeats, their change {100 * pattern.ratio:.1f} % of a new frame's): "
                        f"the repeats dropped, tracked at {content:.4g} fps")
    idx = np.arange(n) if raw_index is None else np.asarray(raw_index, int)
    return StreamReport(info.fps, info.n_frames, n, float(fps), float(content), pattern, int(repeats), idx,
                        tuple(findings))

def inspect_stream(path: str | os.PathLike, threads: int | None = None) -> StreamReport:
    """Decode a whole clip (luma) and say what its frames are against its header (:class:`StreamReport`).

    What :func:`~.track.track_auto` reports in ``AutoTrack.stream``, without tracking: for a
    clip that could not be tracked, or to check a folder of recordings. Raises
    :class:`VideoError` when the frames are unusable.

    Examples
    --------
    >>> rep = inspect_stream("steel-ball.mp4")  # doctest: +SKIP
    >>> rep.frames, rep.fps  # doctest: +SKIP
    (301, 25.0)
    """
    fp = FramePass(os.fspath(path), None, threads)
    try:
        for _ in fp.frames(0):
            pass
    finally:
        fp.close()
    assert fp.stream is not None
    return fp.stream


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
