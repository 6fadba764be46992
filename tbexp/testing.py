"""Helpers for analyzer authors: a record with a known answer, one analyzer run without
installing it, and a check of its declared metrics.

Examples
--------
>>> from tbexp import testing
>>> from tbexp.analyzers import AnalyzerResult, analyzer
>>> @analyzer(name="peak", metrics=[("peak", "rad/s", "largest |θ'|")])
... def peak(record, upstream, params):
...     return AnalyzerResult(metrics={"peak": float(abs(record.omega).max())})
>>> res = testing.run_analyzer(peak, testing.make_record(amplitude=1.0, omega0=2.0, decay=0.0))
>>> round(res.metrics["peak"], 3)
2.0
>>> testing.check_metrics(peak, res)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .analyzers.base import AnalyzerResult, analyzer, declared_metrics, validate_params
from .analyzers.checks import check_result, read_only_record
from .record import Record

__all__ = ["make_record", "run_analyzer", "check_metrics", "as_analyzer"]


def make_record(
    amplitude: float = 0.2,
    omega0: float = 3.0,
    decay: float = 0.05,
    duration: float = 60.0,
    rate: float = 240.0,
    *,
    case: str | None = None,
    theta0_deg: float | None = None,
    **simulate_options: Any,
) -> Record:
    """A record with a closed form, or a simulated one.

    Without ``case``: θ(t) = A e^(−σt) cos(ω0 t) on ``[0, duration]`` at ``rate`` Hz with its
    exact θ' and θ'' (a linear oscillator with amplitude decay rate σ = λ/2, released near
    rest). With ``case`` (and ``theta0_deg``): :func:`tbexp.simulate` of that case.

    Parameters
    ----------
    amplitude, omega0, decay:
        A (rad), ω0 (rad/s), σ (1/s).
    duration, rate:
        s, Hz.

    Returns
    -------
    Record
        ``meta`` carries ``source="synthetic"``, ``theta0``, ``theta0_deg``, ``rate``, ``case``.
    """
    if case is not None:
        from .model.simulate import simulate

        return simulate(case, 10.0 if theta0_deg is None else theta0_deg, duration=duration, rate=rate,
                        **simulate_options)
    t = np.arange(int(round(duration * rate)) + 1) / rate
    e = amplitude * np.exp(-decay * t)
    c, s = np.cos(omega0 * t), np.sin(omega0 * t)
    theta = e * c
    omega = -e * (decay * c + omega0 * s)
    alpha = e * ((decay**2 - omega0**2) * c + 2 * decay * omega0 * s)
    meta = {"source": "synthetic", "case": "synthetic", "rate": rate, "theta0": amplitude,
            "theta0_deg": math.degrees(amplitude), "omega0": omega0, "decay": decay}
    return Record(t=t, theta=theta, omega=omega, alpha=alpha, meta=meta)


def as_analyzer(obj: Any) -> Any:
    """An analyzer object from an analyzer, an analyzer class or a plain function
    ``f(record, upstream, params) -> AnalyzerResult`` (named after the function)."""
    if isinstance(obj, type):
        obj = obj()
    if all(hasattr(obj, a) for a in ("name", "requires", "params", "version")) and callable(obj):
        return obj
    if callable(obj):
        return analyzer(name=obj.__name__)(obj)
    raise TypeError(f"not an analyzer, analyzer class or function: {obj!r}")


def run_analyzer(
    an: Any,
    record: Record,
    params: Mapping[str, Any] | None = None,
    upstream: Mapping[str, AnalyzerResult] | None = None,
) -> AnalyzerResult:
    """Run one analyzer exactly as a sweep does (read-only record, result checks), raising on failure.

    ``upstream`` defaults to the results of its ``requires`` computed by the installed analyzers.
    """
    an = as_analyzer(an)
    if upstream is None:
        from .analyzers.pipeline import AnalysisPlan
        from .analyzers.registry import available_analyzers

        table = dict(available_analyzers())
        table[an.name] = an
        plan = AnalysisPlan.build([an.name], {an.name: dict(params or {})}, table=table)
        return plan.run(record, raise_errors=True).results[an.name]
    p = validate_params(an, params)
    res = an(read_only_record(record), dict(upstream), p)
    check_result(an.name, an, res)
    return res


def check_metrics(an: Any, result: AnalyzerResult) -> None:
    """Assert that the analyzer declares its metrics (with units) and ``result`` returns them all.

    Raises
    ------
    AssertionError
        Listing what is undeclared, missing, without a unit or not a finite float.
    """
    an = as_analyzer(an)
    decl = declared_metrics(an)
    problems = []
    if not decl:
        problems.append("declares no metrics (metrics=[Metric(name, unit, description), ...])")
    problems += [f"metric {m.name!r} has no unit" for m in decl if not m.unit]
    for m in decl:
        if "{" not in m.name and m.name not in result.metrics:
            problems.append(f"declared metric {m.name!r} is missing from the result")
    for k, v in result.metrics.items():
        if not any(m.matches(k) for m in decl):
            problems.append(f"returned metric {k!r} is not declared")
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
            problems.append(f"metric {k!r} is {v!r}, not a finite float")
    if problems:
        raise AssertionError(f"analyzer {an.name!r}: " + "; ".join(problems))


