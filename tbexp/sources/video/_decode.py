"""Decoding passes: frames one after the other (:func:`read_frames`), or one pass whose first
frames are looked at twice (:class:`FramePass`), and a whole clip's stream report."""

from __future__ import annotations

import math
import os
from collections.abc import Iterator

import cv2
import numpy as np

from ..errors import VideoError
from ._capture import VideoInfo, header, open_video
from ._stream import (
    PRIME_FRAMES,
    PRIME_MIN_FRAMES,
    RepeatPattern,
    StreamReport,
    change_grid,
    check_frame_count,
    frame_change,
    frame_sample,
    repeat_mask,
    repeated_frames,
    stream_report,
)

#: Decoded frames a :class:`FramePass` keeps for a second look (bytes): the detection's 0.6 s of
#: luma at 240 fps up to 960×540 (75 MB), or of 1080p up to 60 fps; a larger look is decoded twice.
KEEP_BYTES = 128 * 2**20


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
        self.info: VideoInfo = header(path, self._cap) if info is None else info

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
            assert frame is not None  # the kept frames from the start on are all there (an overflow keeps none)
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

