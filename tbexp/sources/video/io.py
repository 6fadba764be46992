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

This module is the face of three private ones: :mod:`._capture` (the capture, its header,
the frame rate, OpenCV's threads), :mod:`._stream` (the decoded frames against the header:
repeats, frame count, timing) and :mod:`._decode` (the decoding passes).
"""

from __future__ import annotations

from ._capture import (
    FPS_TOLERANCE,
    VideoInfo,
    header,
    open_video,
    opencv_threads,
    probe_video,
    resolve_fps,
    to_gray,
    with_opencv_threads,
)
from ._decode import KEEP_BYTES, FramePass, inspect_stream, read_frames
from ._stream import (
    TAIL_FRACTION,
    FrameTiming,
    RepeatPattern,
    StreamReport,
    check_frame_count,
    frame_timing,
    repeated_frames,
    stream_report,
)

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

