"""Data sources: records from video (tracking), csv files and a study's dataset folder.

- :func:`track_video` — a :class:`~tbexp.record.Record` from a video: ``method="auto"``
  (any ordinary recording, no hints) or ``method="paper"`` (appendix A3);
- :func:`render_video` — a synthetic video of any record, with realism knobs (tests,
  demos, virtual experiments);
- :func:`check_measured` — sanity checks of a measured record against the case model;
- :func:`read_csv_record`, :func:`write_csv_record` — time series exported by other trackers;
- :func:`discover`, :func:`load_entry` — the ``ROOT/<case>/<angle>deg/<repeat>.<ext>`` layout;
- :func:`get_source`, :func:`build_params` — the installed sources (``tbexp.sources`` entry
  points, :mod:`tbexp.sources.registry`) and their parameters, validated from a config.

Every bad input raises a :class:`SourceError` (a ``ValueError``, :class:`tbexp.errors.SourceError`)
naming the file and frame.
"""

from __future__ import annotations

from . import errors as _errors
from .errors import CalibrationError as CalibrationError  # re-exported: the names of errors.__all__
from .errors import CsvError as CsvError
from .errors import DatasetError as DatasetError
from .errors import FrameRateError as FrameRateError
from .errors import SourceError as SourceError
from .errors import TrackLostError as TrackLostError
from .errors import VideoError as VideoError

_LAZY = {  # OpenCV and the readers load on first use: `import tbexp.sources.base` stays light
    "probe_video": ".video", "track_point": ".video", "track_video": ".video",
    "RenderedVideo": ".render", "RenderSettings": ".render", "render_video": ".render",
    "read_csv_record": ".csvfile", "write_csv_record": ".csvfile",
    "DatasetEntry": ".dataset", "discover": ".dataset", "load_calibration": ".dataset", "load_entry": ".dataset",
    "check_measured": ".sanity",
    "get_source": ".registry", "build_params": ".registry",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    deprecated = _errors.deprecated_name(__name__, name)  # TrackingError: now TrackLostError
    if deprecated is not None:
        return deprecated
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    *_errors.__all__,
    "track_video",
    "track_point",
    "probe_video",
    "render_video",
    "RenderedVideo",
    "RenderSettings",
    "read_csv_record",
    "write_csv_record",
    "DatasetEntry",
    "discover",
    "load_entry",
    "load_calibration",
    "check_measured",
    "get_source",
    "build_params",
]
