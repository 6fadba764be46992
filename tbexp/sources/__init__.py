"""Data sources: records from video (tracking), csv files and a study's dataset folder.

- :func:`track_video` — a :class:`~tbexp.record.Record` from a 240 fps video;
- :func:`render_video` — a synthetic video of any record (tests, demos, virtual experiments);
- :func:`read_csv_record`, :func:`write_csv_record` — time series exported by other trackers;
- :func:`discover`, :func:`load_entry` — the ``ROOT/<case>/<angle>deg/<repeat>.<ext>`` layout.

Every bad input raises a :class:`SourceError` (a ``ValueError``) naming the file and frame.
"""

from __future__ import annotations

from .errors import (
    CalibrationError,
    CsvError,
    DatasetError,
    FrameRateError,
    SourceError,
    TrackingError,
    VideoError,
)
from .video import probe_video, track_point, track_video
from .render import RenderedVideo, render_video
from .csvfile import read_csv_record, write_csv_record
from .dataset import DatasetEntry, discover, load_calibration, load_entry

__all__ = [
    "SourceError",
    "VideoError",
    "TrackingError",
    "FrameRateError",
    "CalibrationError",
    "CsvError",
    "DatasetError",
    "track_video",
    "track_point",
    "probe_video",
    "render_video",
    "RenderedVideo",
    "read_csv_record",
    "write_csv_record",
    "DatasetEntry",
    "discover",
    "load_entry",
    "load_calibration",
]
