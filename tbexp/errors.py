"""The tbexp error hierarchy (each maps to an exit code of the ``tbexp`` command)."""

__all__ = ["TbexpError", "ConfigError", "SourceError", "AnalyzerError", "TrackingError", "StoreError"]


class TbexpError(Exception):
    """Root of every tbexp error."""


class ConfigError(TbexpError, ValueError):
    """A config key/value is invalid (names the key)."""


class SourceError(TbexpError, ValueError):
    """A recording/source cannot be loaded (names file/frame)."""


class AnalyzerError(TbexpError):
    """An analyzer is missing, broken or misbehaved."""


class TrackingError(TbexpError):
    """MLflow/tracking failed."""


class StoreError(TbexpError):
    """The result store or the MLflow store is unusable."""


class JobBusy(StoreError):
    """Another live process is running and logging this job on this store: skipped here (exit 5).

    A :class:`StoreError` (kept out of ``__all__``: the public hierarchy is the six classes above).
    """
