"""Track a pendulum in a video and return a :class:`~tbexp.record.Record`.

Two methods (see docs/video.md):

- ``method="auto"`` (default) — any ordinary recording, no hints: the moving bob is found
  against a median background, followed by a predictor and a normalised template match
  (sub-pixel, invariant to flicker), the pivot and arm come from a circle fit to the path,
  time from the container's timestamps (variable frame rates resampled);
- ``method="paper"`` — paper appendix A3 exactly: a 60×60 window, σ = 2 px smoothing and
  the darkness centroid of the black point on the white ball.

Modules: :mod:`.io` (opening, probing, timestamps, rotation, luma; what the decoded frames
are against the header: :func:`~.io.inspect_stream`), :mod:`.locate`
(sub-pixel localisation), :mod:`.detect` (the moving bob), :mod:`.match` (the template match), :mod:`.track`
(the tracking loop; the track and its predictor: :mod:`._trajectory`), :mod:`.geometry` (circle fit, pivot, θ, rest, scale, period),
:mod:`.point_track` (the point tracker of appendix A3), :mod:`.api` (:func:`track_video`), :mod:`.overlay` (contact
sheet, overlay video). The commands ``tbexp track`` and ``tbexp render`` are
:mod:`tbexp.cli.commands.video`. The per-pixel kernels are numba-compiled or their
NumPy/OpenCV references (:mod:`._kernels`, chosen by ``TBEXP_VIDEO_KERNELS=compiled|plain``,
docs/video.md §8).

Every bad input raises a :class:`~tbexp.errors.SourceError` (a ``ValueError``)
naming the file and, where it applies, the frame.
"""

from __future__ import annotations

from .api import METHODS, record_from_track, track_video
from .detect import Detection, detect_bob
from .geometry import ArcFit, angles_about, fit_arc, oscillation_period, rest_angle, scale_from_period
from .io import FPS_TOLERANCE, FrameTiming, StreamReport, VideoInfo, frame_timing, inspect_stream, probe_video
from .locate import Match, PointLocation, locate_point, match_template, smooth_window
from .overlay import contact_sheet, write_overlay
from .point_track import PointTrack, TrackQuality, track_point, track_video_paper
from .track import AutoTrack, track_auto

__all__ = [
    "METHODS",
    "track_video",
    "track_video_paper",
    "track_auto",
    "record_from_track",
    "track_point",
    "probe_video",
    "inspect_stream",
    "frame_timing",
    "detect_bob",
    "fit_arc",
    "angles_about",
    "rest_angle",
    "oscillation_period",
    "scale_from_period",
    "locate_point",
    "smooth_window",
    "match_template",
    "contact_sheet",
    "write_overlay",
    "FPS_TOLERANCE",
    "VideoInfo",
    "FrameTiming",
    "StreamReport",
    "PointLocation",
    "Match",
    "Detection",
    "ArcFit",
    "AutoTrack",
    "PointTrack",
    "TrackQuality",
]
