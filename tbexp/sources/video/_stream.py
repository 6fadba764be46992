"""What the decoded frames say about a stream: repeated frames, the frame count and rate
against the header, and the frames' capture times (variable frame rate)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import VideoError
from ._capture import VideoInfo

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
