"""The analyzer protocol: what a plugin provides and what it returns.

An analyzer is an object with

- ``name``: its registered name (the key other analyzers depend on, and the namespace
  of its metrics: ``<name>.<metric>``);
- ``requires``: names of the analyzers whose results it needs (run first);
- ``params``: a dataclass type of its parameters (validated from the config);
- ``version``: a string that changes whenever its results would change (cache key);
- ``metrics`` (optional but recommended): the :class:`Metric` declarations of what it
  returns (name, unit, description); listed by ``tbexp analyzers``, checked at run time;
- ``__call__(record, upstream, params) -> AnalyzerResult``.

Analyzers never talk to MLflow, never touch files and never import plotting code: they
return numbers, arrays and figure requests; the runner and the tracker do the rest.
Write one as a class, or decorate a function with :func:`analyzer`::

    @analyzer(name="log_decrement", requires=("envelope",), params=LogDecParams,
              metrics=[Metric("q_factor", "1", "quality factor π/δ")])
    def log_decrement(record, upstream, params):
        env = upstream["envelope"].arrays["envelope"]
        ...
        return AnalyzerResult(metrics={"q_factor": q})
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from ..errors import AnalyzerError

__all__ = [
    "AnalyzerResult",
    "Analyzer",
    "analyzer",
    "Metric",
    "FigureRequest",
    "NoParams",
    "validate_params",
    "AnalyzerError",
    "declared_metrics",
    "metric_declared",
]


@dataclass(frozen=True)
class NoParams:
    """For analyzers without parameters."""


@dataclass(frozen=True)
class Metric:
    """A declared metric of an analyzer.

    Attributes
    ----------
    name:
        The metric's name inside its analyzer's namespace; ``{k}`` stands for a run of word
        characters (``mean_decay_rate_h{k}`` declares ``mean_decay_rate_h1``, ``…_h2`` …).
    unit:
        SI unit (``"rad/s"``, ``"s"``, ``"1"`` for dimensionless).
    description:
        One line for ``tbexp analyzers``.

    Examples
    --------
    >>> Metric("q_factor", "1", "quality factor").matches("q_factor")
    True
    >>> Metric("alpha_h{k}", "1").matches("alpha_h2")
    True
    """

    name: str
    unit: str = ""
    description: str = ""

    def matches(self, name: str) -> bool:
        if "{" not in self.name:
            return name == self.name
        pattern = re.sub(r"\\\{\w*\\\}", r"\\w+", re.escape(self.name))
        return re.fullmatch(pattern, name) is not None


@dataclass(frozen=True)
class FigureRequest:
    """A figure an analyzer asks for, by reference: ``target(*args, **kwargs)`` builds it.

    ``target`` is an import path ``"package.module:function"`` returning a matplotlib Figure.
    The runner imports and calls it only for the tests whose figures are logged, so analyzers
    stay free of plotting imports.

    Examples
    --------
    >>> FigureRequest("tbexp.figures.velocity:velocity_envelope_figure", (None, None)).target
    'tbexp.figures.velocity:velocity_envelope_figure'
    """

    target: str
    args: tuple = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def __call__(self) -> Any:
        """Import ``target`` and build the figure (a figure factory, like a plain callable)."""
        import importlib

        mod, _, func = self.target.partition(":")
        return getattr(importlib.import_module(mod), func)(*self.args, **dict(self.kwargs))


@dataclass(frozen=True)
class AnalyzerResult:
    """What an analyzer returns.

    Attributes
    ----------
    metrics:
        Scalar results by name (floats), in the analyzer's namespace: the result store and
        MLflow show them as ``<analyzer>.<metric>`` (built-in analyzers keep their flat names).
    arrays:
        Array results by name (kept in memory for downstream analyzers, made read-only).
    figures:
        By name: a :class:`FigureRequest`, or a zero-argument callable returning a matplotlib
        Figure; built only for the tests whose figures are logged.
    info:
        Small non-numeric facts (strings, ints) worth recording.
    """

    metrics: Mapping[str, float] = field(default_factory=dict)
    arrays: Mapping[str, Any] = field(default_factory=dict)
    figures: Mapping[str, FigureRequest | Callable[[], Any]] = field(default_factory=dict)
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
    metrics: tuple[Metric, ...] = ()

    def __call__(self, record, upstream, params):
        return self.func(record, upstream, params)


def _metric(m: Any) -> Metric:
    if isinstance(m, Metric):
        return m
    if isinstance(m, str):
        return Metric(m)
    if isinstance(m, (tuple, list)) and 1 <= len(m) <= 3:
        return Metric(*m)
    raise TypeError(f"a metric declaration is a Metric, a name or a (name, unit, description) tuple, got {m!r}")


def analyzer(
    *,
    name: str,
    requires: Sequence[str] = (),
    params: type = NoParams,
    version: str = "1",
    metrics: Sequence[Any] = (),
) -> Callable[[Callable[..., AnalyzerResult]], FunctionAnalyzer]:
    """Decorator turning ``f(record, upstream, params) -> AnalyzerResult`` into an analyzer.

    ``metrics`` declares what it returns: :class:`Metric` objects or ``(name, unit,
    description)`` tuples.
    """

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
            metrics=tuple(_metric(m) for m in metrics),
        )

    return wrap


def declared_metrics(an: Any) -> tuple[Metric, ...]:
    """The analyzer's metric declarations (empty when it declares none)."""
    ms = getattr(an, "metrics", None) or ()
    if isinstance(ms, tuple) and all(isinstance(m, Metric) for m in ms):
        return ms  # already declarations (every FunctionAnalyzer): checked once per metric, keep it cheap
    return tuple(_metric(m) for m in ms)


def metric_declared(an: Any, name: str) -> bool:
    """Whether ``name`` is one of the analyzer's declared metrics (always, if it declares none)."""
    decl = declared_metrics(an)
    return not decl or any(m.matches(name) for m in decl)


def _required_fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}


def validate_params(an: Any, values: Mapping[str, Any] | None, *, where: str = "analyzers.params",
                    key: str | None = None) -> Any:
    """Build ``an.params`` from a mapping, reporting unknown keys and wrong types with their path."""
    cls = getattr(an, "params", NoParams)
    values = dict(values or {})
    for k in _required_fields(cls) & set(values):
        if values[k] is None:  # the config node shows a required field as null
            del values[k]
    path = f"{where}.{key or an.name}"
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"{path}: unknown parameter(s) {unknown}; known: {sorted(known)}")
    for k, value in values.items():
        default = known[k].default
        if default is not dataclasses.MISSING and default is not None and value is not None:
            want = type(default)
            if want is float and isinstance(value, int) and not isinstance(value, bool):
                values[k] = float(value)
                continue
            if want is bool and not isinstance(value, bool) or (want is not bool and isinstance(value, bool)):
                raise ValueError(f"{path}.{k}: expected {want.__name__}, got {value!r}")
            if not isinstance(value, want):
                raise ValueError(f"{path}.{k}: expected {want.__name__}, got {type(value).__name__} {value!r}")
            if want is float and not math.isfinite(value):
                raise ValueError(f"{path}.{k}: must be finite, got {value!r}")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        first = msg.split(" ", 1)[0]
        if first in known:  # "left must be …": name the key
            raise ValueError(f"{path}.{first}: {msg}") from None
        raise ValueError(f"{path}: {msg}") from None


def default_params(an: Any) -> dict[str, Any] | None:
    """The parameter defaults of an analyzer (``None`` if some parameter has no default)."""
    cls = getattr(an, "params", NoParams)
    try:
        return dataclasses.asdict(cls())
    except TypeError:
        return None
