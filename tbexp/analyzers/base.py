"""The analyzer protocol: what a plugin provides and what it returns.

An analyzer is an object with

- ``name``: a unique string (the key other analyzers depend on);
- ``requires``: names of the analyzers whose results it needs (run first);
- ``params``: a dataclass type of its parameters (validated from the config);
- ``version``: a string that changes whenever its results would change (cache key);
- ``__call__(record, upstream, params) -> AnalyzerResult``.

Analyzers never talk to MLflow or touch files: they return numbers, arrays and
figure factories; the runner and the tracker do the rest. Write one as a class, or
decorate a function with :func:`analyzer`::

    @analyzer(name="log_decrement", requires=("envelope",), params=LogDecParams)
    def log_decrement(record, upstream, params):
        env = upstream["envelope"].arrays["envelope"]
        ...
        return AnalyzerResult(metrics={"q_factor": q})
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

__all__ = ["AnalyzerResult", "Analyzer", "analyzer", "NoParams", "validate_params", "AnalyzerError"]


class AnalyzerError(ValueError):
    """An analyzer could not produce its result for this record (recorded, the sweep goes on)."""


@dataclass(frozen=True)
class NoParams:
    """For analyzers without parameters."""


@dataclass(frozen=True)
class AnalyzerResult:
    """What an analyzer returns.

    Attributes
    ----------
    metrics:
        Scalar results by name (floats). Names are global across analyzers
        (``bandwidth``, ``storage_time`` …) and become MLflow metrics.
    arrays:
        Array results by name (kept in memory for downstream analyzers and figures).
    figures:
        Figure factories by name: zero-argument callables returning a matplotlib Figure,
        called only for the tests whose figures are logged.
    info:
        Small non-numeric facts (strings, ints) worth recording.
    """

    metrics: Mapping[str, float] = field(default_factory=dict)
    arrays: Mapping[str, Any] = field(default_factory=dict)
    figures: Mapping[str, Callable[[], Any]] = field(default_factory=dict)
    info: Mapping[str, Any] = field(default_factory=dict)


@runtime_checkable
class Analyzer(Protocol):
    name: str
    requires: tuple[str, ...]
    params: type
    version: str

    def __call__(self, record: Any, upstream: Mapping[str, AnalyzerResult], params: Any) -> AnalyzerResult: ...


@dataclass(frozen=True)
class FunctionAnalyzer:
    """An analyzer made from a plain function by :func:`analyzer`."""

    name: str
    func: Callable[..., AnalyzerResult]
    requires: tuple[str, ...] = ()
    params: type = NoParams
    version: str = "1"
    description: str = ""

    def __call__(self, record, upstream, params):
        return self.func(record, upstream, params)


def analyzer(
    *,
    name: str,
    requires: tuple[str, ...] | list[str] = (),
    params: type = NoParams,
    version: str = "1",
) -> Callable[[Callable[..., AnalyzerResult]], FunctionAnalyzer]:
    """Decorator turning ``f(record, upstream, params) -> AnalyzerResult`` into an analyzer."""

    def wrap(func):
        if not dataclasses.is_dataclass(params):
            raise TypeError(f"analyzer {name!r}: params must be a dataclass type")
        return FunctionAnalyzer(
            name=name,
            func=func,
            requires=tuple(requires),
            params=params,
            version=str(version),
            description=(func.__doc__ or "").strip().split("\n")[0],
        )

    return wrap


def validate_params(an: Any, values: Mapping[str, Any] | None, *, where: str = "analyzers.params") -> Any:
    """Build ``an.params`` from a mapping, reporting unknown keys and wrong types with their path."""
    cls = getattr(an, "params", NoParams)
    values = dict(values or {})
    path = f"{where}.{an.name}"
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"{path}: unknown parameter(s) {unknown}; known: {sorted(known)}")
    for key, value in values.items():
        default = known[key].default
        if default is not dataclasses.MISSING and default is not None and value is not None:
            want = type(default)
            if want is float and isinstance(value, int) and not isinstance(value, bool):
                values[key] = float(value)
                continue
            if want is bool and not isinstance(value, bool) or (want is not bool and isinstance(value, bool)):
                raise ValueError(f"{path}.{key}: expected {want.__name__}, got {value!r}")
            if not isinstance(value, want):
                raise ValueError(f"{path}.{key}: expected {want.__name__}, got {type(value).__name__} {value!r}")
            if want is float and not math.isfinite(value):
                raise ValueError(f"{path}.{key}: must be finite, got {value!r}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None
