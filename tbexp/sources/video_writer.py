"""Writing synthetic videos: OpenCV's ``VideoWriter`` and, for what it cannot do, PyAV.

OpenCV's ``VideoWriter`` (opencv-python-headless) writes a constant frame rate and, in the
wheels on PyPI, no H.264 or HEVC (its bundled FFmpeg has no encoder for them: ``avc1``,
``H264``, ``X264`` and ``hev1`` fail to open). It is used for ``mp4v`` (MPEG-4 part 2),
``MJPG``, ``XVID``, ``FFV1``. Three things go through PyAV (the ``av`` package, FFmpeg's
libraries with libx264/libx265, an optional test dependency):

- ``codec="h264"`` / ``"hevc"`` (libx264 / libx265, yuv420p, ``crf`` quality), like a phone;
- real per-frame timestamps (variable frame rate): each frame's pts is its capture time in
  a 1/90000 s time base;
- rotation metadata: the stored frames are rotated and the mp4 track header's display
  matrix (``tkhd``) says how to turn them upright, as phones record portrait video.
"""

from __future__ import annotations

import os
import struct
from fractions import Fraction

import cv2
import numpy as np

__all__ = ["PYAV_CODECS", "FrameWriter", "set_mp4_rotation", "jittered_times"]

#: Codec names that are written with PyAV (name → FFmpeg encoder).
PYAV_CODECS = {"h264": "libx264", "hevc": "libx265", "h265": "libx265"}

_MATRICES = {  # tkhd display matrices (16.16 fixed point; w in 2.30) for clockwise rotations
    0: (65536, 0, 0, 0, 65536, 0, 0, 0, 1 << 30),
    90: (0, 65536, 0, -65536, 0, 0, 0, 0, 1 << 30),
    180: (-65536, 0, 0, 0, -65536, 0, 0, 0, 1 << 30),
    270: (0, -65536, 0, 65536, 0, 0, 0, 0, 1 << 30),
}
_ROTATE_STORED = {90: cv2.ROTATE_90_COUNTERCLOCKWISE, 180: cv2.ROTATE_180, 270: cv2.ROTATE_90_CLOCKWISE}


def jittered_times(duration: float, fps: float, jitter: float, *, seed: int = 0) -> np.ndarray:
    """Frame times (s, from 0) with intervals ``(1 ± jitter) / fps`` (uniform), up to ``duration``.

    Examples
    --------
    >>> t = jittered_times(1.0, 30.0, 0.2)
    >>> bool(np.all(np.abs(np.diff(t) * 30 - 1) <= 0.2 + 1e-12))
    True
    """
    rng = np.random.default_rng(seed)
    n = int(duration * fps * 1.5) + 2
    dt = (1.0 + jitter * rng.uniform(-1.0, 1.0, n)) / fps
    t = np.concatenate([[0.0], np.cumsum(dt)])
    return t[t <= duration + 1e-12]


def set_mp4_rotation(path: str | os.PathLike, rotation: int) -> None:
    """Write a clockwise display rotation (0/90/180/270°) into an mp4/mov's video track header."""
    if rotation not in _MATRICES:
        raise ValueError(f"rotation must be 0, 90, 180 or 270, got {rotation!r}")
    path = os.fspath(path)
    with open(path, "rb") as fh:
        data = bytearray(fh.read())
    i = data.find(b"tkhd")
    if i < 0:
        raise ValueError(f"{path!r}: no mp4 track header (rotation needs an .mp4 or .mov file)")
    version = data[i + 4]
    off = i + 8 + (20 if version == 0 else 32) + 16
    data[off : off + 36] = struct.pack(">9i", *_MATRICES[rotation])
    with open(path, "wb") as fh:
        fh.write(data)


class FrameWriter:
    """Write BGR frames (displayed orientation) with OpenCV, or with PyAV when needed.

    Parameters
    ----------
    path:
        Output file.
    codec:
        A FourCC for OpenCV (``mp4v``, ``MJPG``…) or ``h264``/``hevc`` (PyAV).
    fps:
        Nominal frame rate (Hz).
    size:
        ``(width, height)`` as displayed.
    variable:
        Per-frame timestamps will be given (PyAV only; ``mp4v`` is then written by PyAV too).
    rotation:
        Rotation metadata (clockwise degrees; mp4/mov).
    crf:
        Quality of libx264/libx265 (lower is better; 23 is FFmpeg's default).
    """

    def __init__(self, path, codec: str, fps: float, size: tuple[int, int], *, variable: bool = False,
                 rotation: int = 0, crf: int = 23):
        self.path = os.fspath(path)
        self.rotation = int(rotation) % 360
        w, h = size
        sw, sh = (h, w) if self.rotation in (90, 270) else (w, h)
        self.pyav = codec.lower() in PYAV_CODECS or variable
        if self.pyav:
            try:
                import av
            except ImportError as exc:  # pragma: no cover - depends on the environment
                raise ValueError(f"codec {codec!r} / variable frame timing needs PyAV (pip install av): {exc}") from None
            enc = PYAV_CODECS.get(codec.lower(), {"mp4v": "mpeg4", "mjpg": "mjpeg"}.get(codec.lower(), codec))
            self._c = av.open(self.path, "w")
            stream = self._c.add_stream(enc, rate=Fraction(fps).limit_denominator(100000))
            from av.video.stream import VideoStream  # where every PyAV tbexp allows has it (av.VideoStream: 13+)

            assert isinstance(stream, VideoStream), f"{enc!r} is not a video codec"
            self._s = stream
            self._s.width, self._s.height = sw, sh
            self._s.pix_fmt = "yuvj420p" if enc == "mjpeg" else "yuv420p"
            self._s.time_base = Fraction(1, 90000)
            self._s.codec_context.time_base = Fraction(1, 90000)
            if enc in ("libx264", "libx265"):
                self._s.options = {"crf": str(int(crf)), "preset": "veryfast",
                                   **({"x265-params": "log-level=error"} if enc == "libx265" else {})}
            self._av = av
            self._k = 0
            self._fps = fps
        else:
            self._w = cv2.VideoWriter(self.path, cv2.VideoWriter.fourcc(*codec), fps, (sw, sh), isColor=True)
            if not self._w.isOpened():
                raise ValueError(f"cannot open a {codec!r} video writer for {self.path!r} (OpenCV's FFmpeg has no "
                                 "such encoder; h264/hevc are written with PyAV)")

    def write(self, bgr: np.ndarray, t: float | None = None) -> None:
        """Write one frame (displayed orientation) at time ``t`` (s; default index / fps)."""
        if self.rotation:
            bgr = cv2.rotate(bgr, _ROTATE_STORED[self.rotation])
        if not self.pyav:
            self._w.write(bgr)
            return
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24")
        tt = self._k / self._fps if t is None else float(t)
        frame.pts = int(round(tt * 90000))
        frame.time_base = self._s.time_base
        self._k += 1
        for pk in self._s.encode(frame):
            self._c.mux(pk)

    def close(self) -> None:
        """Flush and close; then write the rotation metadata."""
        if self.pyav:
            for pk in self._s.encode():
                self._c.mux(pk)
            self._c.close()
        else:
            self._w.release()
        if self.rotation:
            set_mp4_rotation(self.path, self.rotation)
