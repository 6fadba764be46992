"""Errors raised by the data sources (video, csv, dataset).

Every bad input is a :class:`SourceError`, a subclass of :class:`tbexp.errors.SourceError`
(a :class:`ValueError`) that carries
the file (``path``) and, where it applies, the frame number (``frame``), so a study runner
can catch it per test, record it and go on.
"""

from __future__ import annotations

import os

from ..errors import SourceError as _SourceError

__all__ = [
    "SourceError",
    "VideoError",
    "TrackingError",
    "FrameRateError",
    "CalibrationError",
    "CsvError",
    "DatasetError",
]


class SourceError(_SourceError):
    """A source could not turn a file into a record.

    Parameters
    ----------
    message:
        What went wrong (the path and frame are appended).
    path:
        The file or folder concerned.
    frame:
        The frame number (0-based) where it happened, if it applies.
    """

    def __init__(self, message: str, *, path: str | os.PathLike | None = None, frame: int | None = None):
        self.path = None if path is None else os.fspath(path)
        self.frame = None if frame is None else int(frame)
        self.reason = message
        where = []
        if self.path is not None:
            where.append(f"file {self.path!r}")
        if self.frame is not None:
            where.append(f"frame {self.frame}")
        super().__init__(f"{message} ({', '.join(where)})" if where else message)


class VideoError(SourceError):
    """The file is not a readable video, or it is truncated / fails to decode mid-way."""


class TrackingError(VideoError):
    """The tracking point was lost: it left the window or the frame, or lost its contrast."""


class FrameRateError(VideoError):
    """The frame rate given by the user disagrees with the file's and was not confirmed."""


class CalibrationError(VideoError):
    """The pixel scale or the rest point could not be measured from the video."""


class CsvError(SourceError):
    """A csv time series is malformed (missing column, non-numeric values, time gaps)."""


class DatasetError(SourceError):
    """A dataset folder is missing, empty or badly laid out, or its sidecar is invalid."""
