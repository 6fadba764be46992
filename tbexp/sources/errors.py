"""Errors raised by the data sources (video, csv, dataset).

Every bad input is a :class:`~tbexp.errors.SourceError` (a :class:`ValueError`) that carries
the file (``path``) and, where it applies, the frame number (``frame``), so a study runner
can catch it per test, record it and go on. ``TrackingError`` (the old name of
:class:`TrackLostError`) is a deprecated alias that warns.
"""

from __future__ import annotations

import warnings

from ..errors import SourceError

__all__ = [
    "SourceError",
    "VideoError",
    "TrackLostError",
    "FrameRateError",
    "CalibrationError",
    "CsvError",
    "DatasetError",
]


class VideoError(SourceError):
    """The file is not a readable video, or it is truncated / fails to decode mid-way."""


class TrackLostError(VideoError):
    """The object could not be tracked: none found, or it was lost (it left the window or the frame,
    or lost its contrast)."""


class FrameRateError(VideoError):
    """The frame rate given by the user disagrees with the file's and was not confirmed."""


class CalibrationError(VideoError):
    """The pixel scale or the rest point could not be measured from the video."""


class CsvError(SourceError):
    """A csv time series is malformed (missing column, non-numeric values, time gaps)."""


class DatasetError(SourceError):
    """A dataset folder is missing, empty or badly laid out, or its sidecar is invalid."""


_DEPRECATED = {"TrackingError": ("TrackLostError", TrackLostError)}


def deprecated_name(module: str, name: str):
    """The class a deprecated name of :mod:`tbexp.sources` stands for, with a warning (else None)."""
    if name not in _DEPRECATED:
        return None
    new, cls = _DEPRECATED[name]
    warnings.warn(f"{module}.{name} is deprecated: use {module}.{new}", DeprecationWarning, stacklevel=3)
    return cls


def __getattr__(name: str):
    cls = deprecated_name(__name__, name)
    if cls is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return cls
