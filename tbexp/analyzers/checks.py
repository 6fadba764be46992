"""Guards around one analyzer call: read-only inputs, result checks, failure descriptions."""

from __future__ import annotations

import dataclasses
import math
import numbers
import traceback
import types
from typing import Any

import numpy as np

from .base import AnalyzerError, AnalyzerResult, declared_metrics

__all__ = ["read_only_record", "freeze_result", "check_result", "describe_failure", "location", "ResultError"]


def _ro(a: Any) -> Any:
    if isinstance(a, np.ndarray):
        v = a.view()
        v.flags.writeable = False
        return v
    return a


def read_only_record(record: Any) -> Any:
    """The record with read-only views of its arrays (and energies) and a read-only ``meta``.

    Examples
    --------
    >>> import numpy as np, tbexp
    >>> t = np.linspace(0, 1, 5)
    >>> rec = read_only_record(tbexp.Record(t=t, theta=t, omega=t, alpha=t))
    >>> rec.omega.flags.writeable, t.flags.writeable
    (False, True)
    """
    if not dataclasses.is_dataclass(record) or isinstance(record, type):
        return record
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(record):
        if not f.init:
            continue
        v = getattr(record, f.name)
        if isinstance(v, np.ndarray):
            changes[f.name] = _ro(v)
        elif dataclasses.is_dataclass(v) and not isinstance(v, type) and f.name == "energies":
            changes[f.name] = dataclasses.replace(v, **{g.name: _ro(getattr(v, g.name)) for g in dataclasses.fields(v)
                                                        if g.init and isinstance(getattr(v, g.name), np.ndarray)})
        elif f.name == "meta" and isinstance(v, dict):
            changes[f.name] = types.MappingProxyType(v)
    return dataclasses.replace(record, **changes) if changes else record


def _freeze(obj: Any, depth: int = 0) -> None:
    if isinstance(obj, np.ndarray):
        obj.flags.writeable = False
    elif depth < 3 and dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            _freeze(getattr(obj, f.name, None), depth + 1)
    elif depth < 3 and isinstance(obj, (list, tuple)):
        for x in obj:
            _freeze(x, depth + 1)


def freeze_result(res: AnalyzerResult) -> None:
    """Make an analyzer's arrays read-only before they reach the analyzers downstream."""
    for v in res.arrays.values():
        _freeze(v)


class ResultError(AnalyzerError):
    """An analyzer returned something that is not a valid result (no location: it is the return value)."""


def _what(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return f"an ndarray of shape {v.shape}"
    if isinstance(v, str):
        return f"a str ({v[:40]!r})"
    name = type(v).__name__
    return f"{'an' if name[:1] in 'aeiouAEIOU' else 'a'} {name}"


def check_result(key: str, an: Any, res: Any) -> None:
    """Raise :class:`AnalyzerError` with a type-specific message if ``res`` is not a valid result."""
    if not isinstance(res, AnalyzerResult):
        hint = " (wrap the numbers: AnalyzerResult(metrics={...}))" if isinstance(res, dict) else ""
        raise ResultError(f"analyzer {key!r} returned {_what(res)}, expected an AnalyzerResult{hint}")
    if not isinstance(res.metrics, dict) and not hasattr(res.metrics, "items"):
        raise ResultError(f"analyzer {key!r} returned metrics as {_what(res.metrics)}, expected a dict name -> float")
    for m, v in res.metrics.items():
        if not isinstance(m, str) or not m:
            raise ResultError(f"analyzer {key!r} returned a metric named {m!r}, expected a non-empty str")
        if isinstance(v, np.ndarray) and v.ndim == 0:
            v = v[()]
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
            extra = " (put arrays in AnalyzerResult.arrays)" if isinstance(v, (np.ndarray, list, tuple)) else ""
            raise ResultError(f"analyzer {key!r} returned {_what(v)} for metric {m!r}, expected a float{extra}")
        if not math.isfinite(float(v)):
            raise ResultError(f"analyzer {key!r} returned a non-finite value ({float(v)}) for metric {m!r}")
    decl = declared_metrics(an)
    undeclared = sorted(m for m in res.metrics if decl and not any(d.matches(m) for d in decl))
    if undeclared:
        raise ResultError(
            f"analyzer {key!r} returned undeclared metric(s) {undeclared}; declared: {[d.name for d in decl]}"
        )


def location(tb: Any) -> str:
    """Where an exception was raised: ``/full/path/file.py:12 in func (module pkg.mod)``."""
    last = None
    while tb is not None:
        last = tb
        tb = tb.tb_next
    if last is None:
        return "unknown location"
    frame = last.tb_frame
    mod = frame.f_globals.get("__name__", "?")
    return f"{frame.f_code.co_filename}:{last.tb_lineno} in {frame.f_code.co_name} (module {mod})"


def describe_failure(key: str, exc: BaseException) -> tuple[str, str]:
    """A one-line reason naming the analyzer and the location, and the full traceback."""
    msg = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, ValueError) and "read-only" in str(exc):
        msg += (f" — analyzer {key!r} tried to modify its input: record arrays and upstream results "
                "are read-only (copy first, e.g. np.array(record.omega))")
    if not isinstance(exc, ResultError):
        msg += f" (at {location(exc.__traceback__)})"
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return msg, f"analyzer {key!r} failed:\n{tb}"
