"""Run analyzers on a record in dependency order, isolated from each other.

:func:`analyze` is the public one-call form (``tbexp.analyze(record) -> dict``);
:class:`AnalysisPlan` is what the runner builds once per job (parameters validated and
declared metric names checked before the first test) and applies to every test, recording
failures instead of raising them.

Isolation: every analyzer sees the record through read-only views of its arrays, upstream
results' arrays are made read-only once their analyzer returns, and each analyzer's metrics
live in its own namespace (``<analyzer>.<metric>``; the built-in analyzers keep their flat
names ``bandwidth``, ``storage_time`` … as aliases).

A third-party analyzer (not built in) cannot reach around that: it is given copies of the
record and of its upstream results whose memory cannot be made writable (``setflags(write=True)``
fails, on the array and on its ``base``), and a checksum of every array of the record and of
every result so far is taken before and after it; a change (through ``ctypes``, ``gc``, the
original record) fails that analyzer by name, and the analyzers after it get the record's
pristine copy. The built-in analyzers are trusted.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError
from .base import AnalyzerResult, declared_metrics, default_params, validate_params
from .checks import (
    InputModified,
    array_sums,
    changed_arrays,
    check_result,
    describe_failure,
    freeze_result,
    read_only_record,
    sealed_record,
    sealed_result,
)
from .registry import Entry, Registry, is_builtin, registry

__all__ = ["DEFAULT_ANALYZERS", "AnalysisPlan", "Analysis", "analyze", "metric_key"]

DEFAULT_ANALYZERS = ("envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts")


def metric_key(key: str, metric: str, builtin: bool = False) -> str:
    """The name a metric is stored and logged under: ``<analyzer>.<metric>`` (flat for built-ins)."""
    return metric if builtin else f"{key.replace(':', '.')}.{metric}"


@dataclass(frozen=True)
class Analysis:
    """The results of all analyzers on one record.

    ``metrics`` holds the stored names (built-ins flat, plugins ``<analyzer>.<metric>``);
    ``results`` the raw :class:`AnalyzerResult` of each analyzer by its plan key.
    """

    metrics: dict[str, float]
    results: dict[str, AnalyzerResult]
    errors: dict[str, str] = field(default_factory=dict)  # analyzer -> reason
    tracebacks: dict[str, str] = field(default_factory=dict)  # analyzer -> formatted traceback
    timings: dict[str, float] = field(default_factory=dict)  # analyzer -> seconds it took (its guard included)

    @property
    def ok(self) -> bool:
        return not self.errors

    def qualified(self) -> dict[str, float]:
        """Every metric under its namespaced name ``<analyzer>.<metric>``."""
        return {metric_key(k, m): float(v) for k, r in self.results.items() for m, v in r.metrics.items()}

    def figures(self) -> dict[str, Any]:
        """Figure name -> :class:`FigureRequest` or factory, over all analyzers."""
        out: dict[str, Any] = {}
        for res in self.results.values():
            out.update(res.figures)
        return out


def _plan_order(names: Sequence[str], reg: Registry, disable: Sequence[str]) -> list[tuple[str, Entry]]:
    order: list[tuple[str, Entry]] = []
    done: set[str] = set()
    visiting: set[str] = set()

    def visit(name: str, chain: tuple[str, ...]):
        key, entry = reg.resolve(name, disable, required_by=chain[-1] if chain else None)
        if key in done:
            return
        if key in visiting:
            raise ConfigError(f"analyzer dependency cycle: {' -> '.join(chain + (key,))}")
        visiting.add(key)
        for dep in entry.analyzer.requires:
            visit(dep, chain + (key,))
        visiting.discard(key)
        done.add(key)
        order.append((key, entry))

    for n in names:
        visit(n, ())
    return order


def _check_declared_clash(order: Sequence[tuple[str, Entry]]) -> None:
    owner: dict[str, str] = {}
    for key, e in order:
        for m in declared_metrics(e.analyzer):
            if m.name in owner:
                raise ConfigError(
                    f"analyzers: metric {m.name!r} is declared by both {owner[m.name]} and {key!r} "
                    f"({e.qualified}); run only one of them or switch one off with analyzers.disable=[...]"
                )
            owner[m.name] = f"{key!r} ({e.qualified})"


@dataclass(frozen=True)
class AnalysisPlan:
    """Analyzers in dependency order with validated parameters."""

    analyzers: tuple[Any, ...]
    params: Mapping[str, Any]  # plan key -> params dataclass instance
    entries: tuple[Entry, ...] = ()
    keys: tuple[str, ...] = ()
    deps: tuple[Mapping[str, str], ...] = ()  # per analyzer: required name -> plan key
    registry: Registry | None = field(default=None, compare=False, repr=False)

    @classmethod
    def build(
        cls,
        names: Sequence[str] | None = None,
        params: Mapping[str, Mapping[str, Any]] | None = None,
        table: Mapping[str, Any] | Registry | None = None,
        disable: Sequence[str] = (),
    ) -> AnalysisPlan:
        """Resolve, order and validate; :class:`~tbexp.errors.ConfigError` names what is wrong.

        ``params`` may hold entries for analyzers that do not run (the config carries every
        installed analyzer's defaults): only non-default values for them are an error.
        """
        reg = registry() if table is None else table if isinstance(table, Registry) else Registry.from_table(table)
        names = list(DEFAULT_ANALYZERS if names is None else names)
        disable = list(disable or ())
        params = {k: dict(v or {}) for k, v in dict(params or {}).items()}
        order = _plan_order(names, reg, disable)
        _check_declared_clash(order)
        keys = [k for k, _ in order]
        for k in sorted(set(params) - set(keys)):
            try:
                _, e = reg.resolve(k)
            except ConfigError as exc:
                raise ConfigError(f"analyzers.params.{k}: {exc}") from None
            try:
                given = dataclasses.asdict(validate_params(e.analyzer, params[k], key=k))
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
            if given != default_params(e.analyzer):
                changed = sorted(p for p, v in given.items() if v != (default_params(e.analyzer) or {}).get(p))
                raise ConfigError(
                    f"analyzers.params.{k}: parameter(s) {changed} set for analyzer {k!r}, which does not run; "
                    f"running: {keys}"
                )
        ps = {}
        for k, e in order:
            try:
                ps[k] = validate_params(e.analyzer, params.get(k), key=k)
            except ValueError as exc:
                raise ConfigError(str(exc)) from None
        deps = tuple({d: reg.resolve(d, disable)[0] for d in e.analyzer.requires} for _, e in order)
        return cls(analyzers=tuple(e.analyzer for _, e in order), params=ps, entries=tuple(e for _, e in order),
                   keys=tuple(keys), deps=deps, registry=reg)

    @property
    def names(self) -> tuple[str, ...]:
        return self.keys or tuple(a.name for a in self.analyzers)

    def versions(self) -> dict[str, str]:
        """Analyzer key -> ``version@module`` (part of the cache key)."""
        out = {}
        for k, e in zip(self.names, self.entries, strict=False):
            out[k] = f"{e.analyzer.version}@{e.value.split(':')[0]}"
        return out

    def tags(self) -> dict[str, str]:
        """MLflow tags: each analyzer's version and every installed plugin distribution's version."""
        out = {f"tbexp.analyzer.{k.replace(':', '.')}": f"{e.analyzer.version} ({e.dist} {e.dist_version})"
               for k, e in zip(self.names, self.entries, strict=False)}
        reg = self.registry
        for e in (reg.entries if reg is not None else self.entries):
            if not e.builtin:
                out[f"tbexp.plugin.{e.dist}"] = e.dist_version
        return out

    def params_flat(self) -> dict[str, str]:
        """MLflow params: ``analyzer.<key>.<parameter>`` of every running analyzer, resolved."""
        out = {}
        for k, p in self.params.items():
            for f in dataclasses.fields(p):
                out[f"analyzer.{k.replace(':', '.')}.{f.name}"] = str(getattr(p, f.name))
        return out

    def run(self, record: Any, *, raise_errors: bool = False, metrics: dict[str, float] | None = None,
            current: dict[str, str] | None = None) -> Analysis:
        """Run every analyzer; failures are recorded per analyzer (or raised, if asked).

        ``metrics``, if given, is filled as the analyzers complete (so what was computed
        before an interruption, e.g. a timeout, is kept); ``current["analyzer"]`` names the
        analyzer running (for the timeout message).
        """
        results: dict[str, AnalyzerResult] = {}
        metrics = {} if metrics is None else metrics
        errors: dict[str, str] = {}
        tracebacks: dict[str, str] = {}
        timings: dict[str, float] = {}
        all_deps = self.deps or tuple({d: d for d in an.requires} for an in self.analyzers)
        guarded = not all(is_builtin(an) for an in self.analyzers)
        guard = _Guard(record) if guarded else None
        view = guard.view if guard is not None else read_only_record(record)
        for key, an, deps in zip(self.names, self.analyzers, all_deps, strict=False):
            failed = [d for d, k in deps.items() if k not in results]
            if failed:
                errors[key] = f"skipped: required analyzer(s) {failed} failed"
                continue
            if current is not None:
                current["analyzer"] = key
            builtin = is_builtin(an)
            if guard is not None:
                view = guard.view  # a fresh copy after an analyzer that changed the shared one
            t0 = time.perf_counter()
            try:
                if guard is None or builtin:
                    res = an(view, {d: results[k] for d, k in deps.items()}, self.params[key])
                else:
                    res = guard.call(key, an, {d: results[k] for d, k in deps.items()}, self.params[key], results)
                check_result(key, an, res)
                new = {metric_key(key, m, builtin): float(v) for m, v in res.metrics.items()}
                clash = sorted(set(new) & set(metrics))
                if clash:
                    raise ValueError(f"analyzer {key!r} returned metric(s) {clash} already set by another analyzer")
            except Exception as exc:
                timings[key] = time.perf_counter() - t0
                if raise_errors:
                    raise
                errors[key], tracebacks[key] = describe_failure(key, exc)
                continue
            timings[key] = time.perf_counter() - t0
            freeze_result(res)
            results[key] = res
            metrics.update(new)
            if guard is not None:
                guard.add(key, res)
        if current is not None:
            current.pop("analyzer", None)
        return Analysis(metrics=metrics, results=results, errors=errors, tracebacks=tracebacks, timings=timings)


class _Guard:
    """The checksummed, sealed inputs of the third-party analyzers of one record.

    ``pristine`` is a private sealed copy of the record; ``view`` another one, which the
    built-in analyzers share; each third-party analyzer gets a copy of its own. The checksums
    of the record (as loaded and both copies) and of every result are compared after each
    third-party analyzer.
    """

    def __init__(self, record: Any):
        self.record = record
        self.pristine = sealed_record(record)
        self.view = read_only_record(sealed_record(self.pristine))
        self.ref = array_sums(self.pristine, "record")
        self.results: dict[str, dict[str, bytes]] = {}

    def add(self, key: str, res: AnalyzerResult) -> None:
        self.results[key] = array_sums(res, key)

    def _changed(self, results: Mapping[str, AnalyzerResult]) -> list[str]:
        changed: set[str] = set()
        for obj in (self.record, self.view):  # the private copy is checked only when one of these changed
            changed.update(changed_arrays(self.ref, array_sums(obj, "record")))
        for k, r in results.items():
            if k in self.results:
                changed.update(changed_arrays(self.results[k], array_sums(r, k)))
        return sorted(changed)

    def call(self, key: str, an: Any, upstream: Mapping[str, AnalyzerResult], params: Any,
             results: Mapping[str, AnalyzerResult]) -> AnalyzerResult:
        mine = read_only_record(sealed_record(self.view))
        try:
            res = an(mine, {d: sealed_result(r) for d, r in upstream.items()}, params)
        except Exception as exc:  # the culprit is named whatever it raised (a timeout or Ctrl-C passes on)
            self._check(key, results, exc)
            raise
        self._check(key, results, None)
        return res

    def _check(self, key: str, results: Mapping[str, AnalyzerResult], exc: BaseException | None) -> None:
        changed = self._changed(results)
        if changed:
            self._renew()
            shown = ", ".join(changed[:4]) + (f" and {len(changed) - 4} more" if len(changed) > 4 else "")
            raise InputModified(f"analyzer {key!r} modified memory it was given to read ({shown}): "
                                "record arrays and upstream results are read-only; copy first, "
                                "e.g. np.array(record.omega)") from exc

    def _renew(self) -> None:
        """The analyzers after a culprit get a fresh copy from whichever of the originals is intact."""
        for src in (self.pristine, self.record):
            if not changed_arrays(self.ref, array_sums(src, "record")):
                self.pristine = sealed_record(src)
                self.view = read_only_record(sealed_record(self.pristine))
                return


def analyze(
    record: Any,
    analyzers: Sequence[str] | None = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, float]:
    """The metrics of a record: at least ``bandwidth`` (rad/s), ``storage_time`` (s),
    ``tb_product``, ``tb_product_normalized`` and, when the record carries a model of the
    apparatus (every simulated record, a measured one run with a case), ``input_energy``
    (J kg⁻¹ m⁻²).

    Parameters
    ----------
    record : Record
        A :class:`tbexp.Record`.
    analyzers : sequence of str or None
        Names of the analyzers to run (default: the T-B set); their dependencies are added.
    params : mapping of str to mapping, or None
        Parameters by analyzer name, e.g. ``{"envelope": {"left": "hold"}}``.

    Returns
    -------
    dict of str to float
        Metric name -> value, as stored and logged: the built-in analyzers' metrics under
        their flat names (``bandwidth``, the alias of ``bandwidth.bandwidth``), every other
        analyzer's as ``<analyzer>.<metric>``.

    Examples
    --------
    >>> import tbexp
    >>> m = tbexp.analyze(tbexp.simulate("case1", 10.0, duration=60))
    >>> abs(m["tb_product"] - m["bandwidth"] * m["storage_time"]) < 1e-12
    True
    """
    plan = _default_plan() if analyzers is None and not params else AnalysisPlan.build(analyzers, params)
    return plan.run(record, raise_errors=True).metrics


_DEFAULT_PLAN: list[AnalysisPlan] = []  # the default plan of the current registry (at most one)


def _default_plan() -> AnalysisPlan:
    """``AnalysisPlan.build()`` of the installed analyzers, built once per registry.

    Building resolves, orders and validates: a pure function of the registry, which
    ``registry(refresh=True)`` replaces (the plan is then built again).
    """
    reg = registry()
    if not _DEFAULT_PLAN or _DEFAULT_PLAN[0].registry is not reg:
        _DEFAULT_PLAN[:] = [AnalysisPlan.build(table=reg)]
    return _DEFAULT_PLAN[0]
