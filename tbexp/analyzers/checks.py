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

__all__ = ["read_only_record", "sealed_record", "sealed_result", "array_sums", "changed_arrays", "freeze_result",
           "check_result", "describe_failure", "location", "ResultError", "InputModified"]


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


def _sealed(a: Any) -> Any:
    """A copy of an array in memory that cannot be made writable (its base is an immutable ``bytes``)."""
    if isinstance(a, np.ndarray) and a.dtype != object:
        return np.frombuffer(np.ascontiguousarray(a).tobytes(), dtype=a.dtype).reshape(a.shape)
    return a


def _sealed_deep(obj: Any, depth: int = 0) -> Any:
    if isinstance(obj, np.ndarray):
        return _sealed(obj)
    if depth < 3 and dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        try:
            return dataclasses.replace(obj, **{f.name: _sealed_deep(getattr(obj, f.name), depth + 1)
                                               for f in dataclasses.fields(obj) if f.init})
        except (TypeError, ValueError):  # a dataclass that cannot be rebuilt from its fields: as it is
            return obj
    if depth < 3 and isinstance(obj, tuple) and not hasattr(obj, "_fields"):
        return tuple(_sealed_deep(x, depth + 1) for x in obj)
    if depth < 3 and isinstance(obj, list):
        return [_sealed_deep(x, depth + 1) for x in obj]
    return obj


def sealed_record(record: Any) -> Any:
    """The record with copies of its arrays whose memory cannot be made writable, and a read-only ``meta``.

    Unlike :func:`read_only_record`'s views, ``arr.setflags(write=True)`` fails on these (and on
    their ``base``): what a third-party analyzer is given, it cannot write through.

    Examples
    --------
    >>> import numpy as np, tbexp
    >>> t = np.linspace(0, 1, 5)
    >>> rec = sealed_record(tbexp.Record(t=t, theta=t, omega=t, alpha=t))
    >>> try:
    ...     rec.omega.setflags(write=True)
    ... except ValueError:
    ...     print("refused")
    refused
    """
    if not dataclasses.is_dataclass(record) or isinstance(record, type):
        return record
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(record):
        if not f.init:
            continue
        v = getattr(record, f.name)
        if isinstance(v, np.ndarray) or (f.name == "energies" and dataclasses.is_dataclass(v)):
            changes[f.name] = _sealed_deep(v)
        elif f.name == "meta" and isinstance(v, (dict, types.MappingProxyType)):
            changes[f.name] = types.MappingProxyType(dict(v))
    return dataclasses.replace(record, **changes) if changes else record


def sealed_result(res: AnalyzerResult) -> AnalyzerResult:
    """An upstream result for a third-party analyzer: its arrays as sealed copies (see :func:`sealed_record`)."""
    try:
        return dataclasses.replace(res, arrays={k: _sealed_deep(v) for k, v in res.arrays.items()})
    except (TypeError, ValueError):  # pragma: no cover - an AnalyzerResult always rebuilds
        return res


_NOT_WALKED = ("events", "model")  # exact events (many small dataclasses, no arrays) and the model: not data


def _walk_arrays(obj: Any, name: str, out: dict, depth: int = 0) -> None:
    if obj is None or isinstance(obj, (str, bytes, numbers.Number)):
        return
    if isinstance(obj, np.ndarray):
        if obj.dtype != object:
            out[name] = obj
    elif depth < 3 and dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            if f.name not in _NOT_WALKED:
                _walk_arrays(getattr(obj, f.name, None), f"{name}.{f.name}", out, depth + 1)
    elif depth < 3 and isinstance(obj, (list, tuple)):
        for i, x in enumerate(obj):
            _walk_arrays(x, f"{name}[{i}]", out, depth + 1)
    elif depth < 3 and isinstance(obj, (dict, types.MappingProxyType)):
        for k, x in obj.items():
            _walk_arrays(x, f"{name}[{k!r}]", out, depth + 1)


def array_sums(obj: Any, name: str) -> dict[str, bytes]:
    """A checksum (CRC-32 and the shape) of every array in ``obj`` (a record, a result), by its path.

    Parameters
    ----------
    obj : Any
        A record, an :class:`AnalyzerResult`, or anything holding arrays (dataclasses, lists, dicts).
    name : str
        The path prefix (``record``, ``envelope``…).
    """
    import zlib

    found: dict[str, np.ndarray] = {}
    _walk_arrays(obj, name, found)
    return {k: zlib.crc32(np.ascontiguousarray(a).view(np.uint8).data if a.size else b"").to_bytes(4, "little")
            + str((a.shape, a.dtype.str)).encode() for k, a in found.items()}


def changed_arrays(before: dict[str, bytes], after: dict[str, bytes]) -> list[str]:
    """The paths whose checksum changed (or that appeared or vanished) between two :func:`array_sums`."""
    return sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))


class InputModified(AnalyzerError):
    """A third-party analyzer changed memory it was given to read (found by the checksums around it)."""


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
