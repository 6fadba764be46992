"""The tbexp error tree: every error tbexp raises on purpose is a :class:`TbexpError`.

Each branch maps to an exit code of the ``tbexp`` command::

    TbexpError
    ├── ConfigError (ValueError)        a config key/value is invalid            exit 2
    ├── SourceError (ValueError)        a recording cannot be loaded             exit 2
    │   └── (tbexp.sources.errors: VideoError → TrackLostError, FrameRateError,
    │        CalibrationError; CsvError; DatasetError)
    ├── AnalyzerError (ValueError)      an analyzer could not produce its result exit 2
    │   └── (tbexp.analyzers.checks: InputModified, ResultError)
    ├── StoreError                      the result store or MLflow store unusable exit 2
    │   └── JobBusy                     another live process runs this job        exit 5
    └── MLflowError                     logging to MLflow failed                 exit 4

``TrackingError`` (the old name of :class:`MLflowError`) is a deprecated alias that warns.
"""

from __future__ import annotations

import os
import warnings

__all__ = ["TbexpError", "ConfigError", "SourceError", "AnalyzerError", "MLflowError", "StoreError"]


class TbexpError(Exception):
    """Root of every tbexp error."""


class ConfigError(TbexpError, ValueError):
    """A config key/value is invalid (names the key)."""


class SourceError(TbexpError, ValueError):
    """A source could not turn a file into a record (names the file and the frame).

    A study runner catches it per test, records it and goes on.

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


class AnalyzerError(TbexpError, ValueError):
    """An analyzer could not produce its result for this record (recorded, the sweep goes on)."""


class MLflowError(TbexpError):
    """Logging to MLflow failed (the computed tests stay in the cache)."""


class StoreError(TbexpError):
    """The result store or the MLflow store is unusable."""


class JobBusy(StoreError):
    """Another live process is running and logging this job on this store: skipped here (exit 5).

    A :class:`StoreError` (kept out of ``__all__``: the public tree is the six classes above).
    """


_DEPRECATED = {"TrackingError": ("MLflowError", MLflowError)}


def __getattr__(name: str):
    if name in _DEPRECATED:
        new, cls = _DEPRECATED[name]
        warnings.warn(f"tbexp.errors.{name} is deprecated: use tbexp.errors.{new}", DeprecationWarning, stacklevel=2)
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
