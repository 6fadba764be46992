"""Run analyzers on a record in dependency order.

:func:`analyze` is the public one-call form (``tbexp.analyze(record) -> dict``);
:class:`AnalysisPlan` is what the runner builds once per job (parameters validated
before the first test) and applies to every test, recording failures instead of
raising them.
"""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from .base import AnalyzerResult, validate_params
from .registry import available_analyzers

__all__ = ["DEFAULT_ANALYZERS", "AnalysisPlan", "Analysis", "analyze"]

DEFAULT_ANALYZERS = ("envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts")


@dataclass(frozen=True)
class Analysis:
    """The results of all analyzers on one record."""

    metrics: dict[str, float]
    results: dict[str, AnalyzerResult]
    errors: dict[str, str] = field(default_factory=dict)  # analyzer -> reason

    @property
    def ok(self) -> bool:
        return not self.errors

    def figures(self) -> dict[str, Any]:
        out = {}
        for res in self.results.values():
            out.update(res.figures)
        return out


def _order(names: Sequence[str], table: Mapping[str, Any]) -> list[str]:
    order: list[str] = []
    visiting: set[str] = set()

    def visit(n: str, chain: tuple[str, ...]):
        if n in order:
            return
        if n not in table:
            via = f" (required by {chain[-1]!r})" if chain else ""
            raise ValueError(f"unknown analyzer {n!r}{via}; installed: {sorted(table)}")
        if n in visiting:
            raise ValueError(f"analyzer dependency cycle: {' -> '.join(chain + (n,))}")
        visiting.add(n)
        for dep in table[n].requires:
            visit(dep, chain + (n,))
        visiting.discard(n)
        order.append(n)

    for n in names:
        visit(n, ())
    return order


@dataclass(frozen=True)
class AnalysisPlan:
    """Analyzers in dependency order with validated parameters."""

    analyzers: tuple[Any, ...]
    params: Mapping[str, Any]

    @classmethod
    def build(
        cls,
        names: Sequence[str] | None = None,
        params: Mapping[str, Mapping[str, Any]] | None = None,
        table: Mapping[str, Any] | None = None,
    ) -> "AnalysisPlan":
        table = available_analyzers() if table is None else table
        names = list(DEFAULT_ANALYZERS if names is None else names)
        params = dict(params or {})
        order = _order(names, table)
        stray = sorted(set(params) - set(order))
        if stray:
            raise ValueError(
                f"analyzers.params: parameters given for analyzer(s) {stray} that do not run; running: {order}"
            )
        ps = {n: validate_params(table[n], params.get(n)) for n in order}
        return cls(analyzers=tuple(table[n] for n in order), params=ps)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.analyzers)

    def versions(self) -> dict[str, str]:
        """Analyzer name -> version string (part of the cache key)."""
        out = {}
        for a in self.analyzers:
            mod = getattr(type(a), "__module__", "")
            func = getattr(a, "func", None)
            if func is not None:
                mod = func.__module__
            out[a.name] = f"{a.version}@{mod}"
        return out

    def run(self, record: Any, *, raise_errors: bool = False, metrics: dict[str, float] | None = None) -> Analysis:
        """Run every analyzer; failures are recorded per analyzer (or raised, if asked).

        ``metrics``, if given, is filled as the analyzers complete (so what was computed
        before an interruption, e.g. a timeout, is kept).
        """
        results: dict[str, AnalyzerResult] = {}
        metrics = {} if metrics is None else metrics
        owner: dict[str, str] = {}
        errors: dict[str, str] = {}
        for an in self.analyzers:
            failed = [d for d in an.requires if d not in results]
            if failed:
                errors[an.name] = f"skipped: required analyzer(s) {failed} failed"
                continue
            try:
                res = an(record, {d: results[d] for d in an.requires}, self.params[an.name])
                if not isinstance(res, AnalyzerResult):
                    raise TypeError(f"analyzer {an.name!r} returned {type(res).__name__}, not AnalyzerResult")
                bad = {k: v for k, v in res.metrics.items() if not _finite(v)}
                if bad:
                    raise ValueError(f"analyzer {an.name!r} returned non-finite metric(s) {bad}")
                clash = {k: owner[k] for k in res.metrics if k in owner}
                if clash:
                    raise ValueError(f"analyzer {an.name!r} returned metric(s) already set by {clash}")
            except Exception as exc:
                if raise_errors:
                    raise
                errors[an.name] = f"{type(exc).__name__}: {exc}"
                tb = traceback.extract_tb(exc.__traceback__)
                if tb:
                    errors[an.name] += f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})"
                continue
            results[an.name] = res
            for k, v in res.metrics.items():
                metrics[k] = float(v)
                owner[k] = an.name
        return Analysis(metrics=metrics, results=results, errors=errors)


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def analyze(
    record: Any,
    analyzers: Sequence[str] | None = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, float]:
    """The metrics of a record: at least ``bandwidth`` (rad/s), ``storage_time`` (s),
    ``tb_product``, ``tb_product_normalized`` and ``input_energy`` (J kg⁻¹ m⁻²).

    Parameters
    ----------
    record:
        A :class:`tbexp.Record`.
    analyzers:
        Names of the analyzers to run (default: the T-B set); their dependencies are added.
    params:
        Parameters by analyzer name, e.g. ``{"envelope": {"left": "hold"}}``.
    """
    plan = AnalysisPlan.build(analyzers, params)
    return plan.run(record, raise_errors=True).metrics
