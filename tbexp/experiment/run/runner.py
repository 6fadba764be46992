"""The runner: one case over its angle grid, repeated tests, analyzers, per-angle statistics.

Each completed test is persisted at once in the result store (``runs/cache``), so an
interrupted sweep resumes; a failing test (bad input, an analyzer raising, too few
envelope maxima, a timeout) is recorded with its reason and the sweep goes on.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from ..cache.results import ResultStore, TestResult, aggregate
from ..config.hydra_context import job_overrides
from .curves import curve_specs, curve_study, measured_curve_study
from .pool import JobPool, run_batch
from .study import Study, _hash, prepare

__all__ = ["StudyOutcome", "run_study", "outcome_key"]


@dataclass
class StudyOutcome:
    study: Study
    results: list[TestResult]
    rows: list[dict]  # per-angle statistics
    curve: list[TestResult] = field(default_factory=list)  # noise-free simulated curve
    curve_measured: list[TestResult] = field(default_factory=list)  # the same through the measurement chain
    timings: dict[str, float] = field(default_factory=dict)
    cached: int = 0

    @property
    def failed(self) -> list[TestResult]:
        return [r for r in self.results if not r.ok]

    @property
    def outcome_key(self) -> str:
        """What the job's logged runs say (:func:`outcome_key`): it changes with any test's status."""
        return outcome_key(self.study.job_key, self.study.timeout, self.results, self.curve, self.curve_measured)


def outcome_key(job_key: str, timeout: float | None, results, curve=(), curve_measured=()) -> str:
    """The identity of a job's outcome: its key, the timeout and each test's key, status and failure stages.

    Two runs of one job (same ``job_key``) with the same outcome key log the same runs; a retry
    or a rerun with another timeout that changes any test's status changes it, so MLflow's case
    run (tag ``tbexp.outcome_key``) is replaced rather than reused.

    Parameters
    ----------
    job_key : str
        The job's key (:attr:`Study.job_key`).
    timeout : float or None
        The per-test timeout (s).
    results, curve, curve_measured : iterables of TestResult
        The tests and the two model curves.
    """
    def part(rs):
        return [[r.key, r.ok, sorted(r.errors)] for r in rs]

    return _hash({"job": job_key, "timeout": timeout, "tests": part(results), "curve": part(curve),
                  "curve_measured": part(curve_measured)})


def run_study(cfg: Any, *, study: Study | None = None) -> StudyOutcome:
    """Run one case: every test (cached ones reused), the per-angle statistics and the curve.

    Parameters
    ----------
    cfg : omegaconf.DictConfig or mapping
        The composed config of one job.
    study : Study, optional
        The job already prepared from ``cfg`` (:func:`prepare`).

    Returns
    -------
    StudyOutcome
        The tests (in grid order), the per-angle rows, the model curves and the timings.
    """
    t_start = time.perf_counter()
    study = study or prepare(cfg)
    c = study.cfg
    store = ResultStore(study.runs_dir / "cache" / "tests")
    store.check_writable()
    specs = study.source.tests()
    if not specs:
        from ...errors import SourceError

        raise SourceError(f"source {study.source.name!r}: no tests found for case {study.case!r}")
    fig_on = bool(c["figures"]["enabled"]) and bool(c["figures"]["per_angle"])
    first: dict[float, int] = {}
    for i, s in enumerate(specs):
        first.setdefault(s.theta0_deg, i)
    figures_for = set(first.values()) if fig_on else set()
    workers = max(1, int(c["workers"]))
    progress = bool(c["progress"])
    pool = JobPool(c, workers) if workers > 1 else None  # one pool for the tests and both curves
    try:
        results, cached = run_batch(study, specs, store, force=bool(c.get("force")), desc=study.case,
                                     figures_for=figures_for, pool=pool, batch="tests", progress=progress)
        t_tests = time.perf_counter()
        curve: list[TestResult] = []
        curve_measured: list[TestResult] = []
        if c["figures"]["enabled"] and int(c["figures"]["curve_points"]) > 0:
            curve, _ = run_batch(curve_study(study), curve_specs(study), store, force=bool(c.get("force")),
                                  desc=f"{study.case} curve", figures_for=set(), pool=pool, batch="curve",
                                  progress=progress)
            curve_measured, _ = run_batch(measured_curve_study(study), curve_specs(study), store,
                                           force=bool(c.get("force")), desc=f"{study.case} curve as measured",
                                           figures_for=set(), pool=pool, batch="curve_measured",
                                           progress=progress)
    finally:
        if pool is not None:
            pool.close()
    store.put_job(study.job_key, {"cfg": c, "tests": [r.key for r in results], "curve": [r.key for r in curve],
                                  "curve_measured": [r.key for r in curve_measured],
                                  "overrides": job_overrides(), "written": time.time(),
                                  "outcome_key": outcome_key(study.job_key, study.timeout, results, curve,
                                                             curve_measured)})
    t_end = time.perf_counter()
    timings = {"tests": t_tests - t_start, "curve": t_end - t_tests}
    for stage in ("load", "analysis", "figures"):
        timings[f"sum_{stage}"] = float(sum(r.timings.get(stage, 0.0) for r in results))
    return StudyOutcome(study=study, results=results, rows=aggregate(results), curve=curve, timings=timings,
                        cached=cached, curve_measured=curve_measured)
