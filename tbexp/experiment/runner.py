"""The runner: one case over its angle grid, repeated tests, analyzers, per-angle statistics.

Everything a test needs is validated before the first test runs (:func:`prepare`).
Each completed test is persisted at once in the result store (``runs/cache``), so an
interrupted sweep resumes; a failing test (bad input, an analyzer raising, too few
envelope maxima, a timeout) is recorded with its reason and the sweep goes on.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import re
import signal
import threading
import time
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from ..analyzers.pipeline import AnalysisPlan
from ..sources.base import TestSpec, make_source
from .fingerprint import figure_code_version, plugin_versions
from .hydra_context import job_overrides
from .pool import JobPool, run_batch
from .results import ResultStore, TestResult, aggregate

__all__ = ["Study", "StudyOutcome", "prepare", "run_study", "code_version", "to_container", "outcome_key"]


def to_container(cfg: Any) -> dict:
    """A plain, resolved dict from a DictConfig or mapping.

    Parameters
    ----------
    cfg : omegaconf.DictConfig or mapping
        The config; interpolations are resolved, ``???`` values raise.
    """
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(cfg):
            return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
    except ImportError:  # pragma: no cover
        pass
    return json.loads(json.dumps(dict(cfg), default=str))


@cache
def code_version() -> str:
    """Hash of the science and analyzer code (part of every cache key)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for sub in ("model", "signal", "sources", "analyzers", "record.py"):
        p = root / sub
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


DEFAULT_TIMEOUT = 300.0  # s per test (record loading + analyzers), when the config does not say


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:32]


@dataclass
class Study:
    """A validated job: config, source, analysis plan and where results go."""

    cfg: dict
    runs_dir: Path
    source: Any
    plan: AnalysisPlan
    analysis_key: dict

    @property
    def case(self) -> str:
        return str(self.cfg["case"]["name"])

    @property
    def timeout(self) -> float | None:
        """Seconds per test (``timeout`` in the config; default 300 s; null: no limit)."""
        return self.cfg.get("timeout", DEFAULT_TIMEOUT)

    def test_key(self, spec: TestSpec) -> str:
        """The cache key of one test: its source fingerprint and the analysis.

        Parameters
        ----------
        spec : TestSpec
            The test.
        """
        return _hash({"source": self.source.fingerprint(spec), "analysis": self.analysis_key})

    @property
    def plan_trusted(self) -> bool:
        """Whether every analyzer of the plan is built in (else each test runs in a child process)."""
        from ..analyzers.registry import is_builtin

        return all(is_builtin(an) for an in self.plan.analyzers)

    @property
    def job_key(self) -> str:
        """Hash of everything that determines this job's results."""
        # the analyzers enter through analysis_key (running ones, resolved parameters, versions)
        keep = {k: v for k, v in self.cfg.items() if k in ("case", "source", "repeats", "seed", "figures")}
        return _hash({"cfg": keep, "analysis": self.analysis_key})


def resolve_runs_dir(cfg: Mapping[str, Any]) -> Path:
    """The absolute ``runs/`` folder: ``runs_dir`` if set, else ``<launch dir>/runs``.

    Parameters
    ----------
    cfg : mapping of str to Any
        The config (its ``runs_dir``).
    """
    rd = cfg.get("runs_dir")
    if rd:
        return Path(rd).expanduser().resolve()
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return (Path(HydraConfig.get().runtime.cwd) / "runs").resolve()
    except Exception:  # pragma: no cover
        pass
    return (Path.cwd() / "runs").resolve()


def prepare(cfg: Any, *, preflight: bool = True) -> Study:
    """Validate a composed config and build the job (no test runs here).

    Everything is checked before any test and any MLflow call: the whole config
    (:func:`~tbexp.experiment.validate.validate_config`: every key path, value and range,
    names that become paths), the case model and source, the analysis plan and, with
    ``preflight``, the stores (:func:`~tbexp.tracking.store.preflight`: ``runs_dir`` writable,
    ``mlflow.db`` an MLflow SQLite store).

    Parameters
    ----------
    cfg : omegaconf.DictConfig or mapping
        The composed config of one job.
    preflight : bool
        Whether to check the stores too (off in worker processes and in sweep validation).

    Raises
    ------
    ConfigError
        Naming the offending key, value and allowed range, for anything a test would trip over.
    StoreError
        When ``runs_dir`` is not writable or ``mlflow.db`` is empty, foreign or damaged.
    """
    from ..errors import ConfigError
    from .validate import validate_config

    try:
        c = to_container(cfg)
    except Exception as exc:  # omegaconf: a ??? value, a broken interpolation
        key = getattr(exc, "full_key", None)
        raise ConfigError(f"{key or 'config'}: {str(exc).splitlines()[0]}") from None
    validate_config(c)
    try:
        source = make_source(c["source"], c["case"], repeats=int(c.get("repeats", 8)), seed=int(c.get("seed", 0)))
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"case/source config: {exc}") from None
    an = c["analyzers"]
    try:
        plan = AnalysisPlan.build(an.get("run"), an.get("params"), disable=an.get("disable") or ())
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"analyzers: {exc}") from None
    analysis_key = {
        "analyzers": plugin_versions(plan),
        "params": {n: repr(p) for n, p in plan.params.items()},
        "code": code_version(),
    }
    study = Study(cfg=c, runs_dir=resolve_runs_dir(c), source=source, plan=plan, analysis_key=analysis_key)
    if preflight:
        from ..tracking.store import preflight as check_stores

        check_stores(study.runs_dir, c.get("tracking"))
    return study


# --- one test -------------------------------------------------------------------------------
def _png(fig_factory, dpi: int) -> bytes:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = fig_factory()  # a FigureRequest or a plain factory
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


class TestTimeout(BaseException):
    """A test ran past the per-test timeout (a BaseException: analyzers cannot swallow it)."""

    __test__ = False


@contextmanager
def deadline(seconds: float | None):
    """Raise :class:`TestTimeout` in this (main) thread after ``seconds`` (SIGALRM).

    Parameters
    ----------
    seconds : float or None
        The limit (``None`` or 0: none; outside the main thread: none).
    """
    if not seconds or threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_alarm(signum, frame):
        raise TestTimeout(f"exceeded the per-test timeout of {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


def execute_test(study: Study, spec: TestSpec, *, want_figures: bool) -> TestResult:
    """Load and analyse one test, recording (not raising) every failure, within the timeout.

    A timeout is recorded under ``errors["timeout"]`` naming the analyzer (or the loading)
    that was running; ``info["timeout_s"]`` keeps the limit, so a rerun with another limit
    retries the failed tests. Tracebacks of failures go to ``TestResult.tracebacks``.

    Parameters
    ----------
    study : Study
        The job.
    spec : TestSpec
        The test.
    want_figures : bool
        Whether to draw the test's figures.
    """
    res = TestResult(case=spec.case, theta0_deg=spec.theta0_deg, repeat=spec.repeat, key=study.test_key(spec))
    if spec.path:
        res.info["path"] = spec.path
    res.info["timeout_s"] = study.timeout
    if not study.plan_trusted:  # a third-party analyzer runs: in a child process, killed at the deadline
        return _execute_isolated(study, spec, res, want_figures)
    current: dict[str, str] = {}
    t0 = time.perf_counter()
    try:
        with deadline(study.timeout):
            _execute(study, spec, res, want_figures, current)
    except TestTimeout as exc:
        import traceback

        running = current.get("analyzer")
        where = f"while analyzer {running!r} was running" if running else f"while {current.get('stage', 'loading')}"
        res.errors["timeout"] = f"{exc} {where} (after {time.perf_counter() - t0:.1f} s)"
        res.tracebacks["timeout"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    res.figures = _safe_figure_names(res)
    return res


_WARM: set[int] = set()  # the plans whose built-in part this process has run once (imports, compiled kernels)


def _warm_up(study: Study, spec: TestSpec) -> None:
    """Once per plan and process: load one record and run the built-in analyzers here, unguarded.

    Each test of a plan with a plugin runs in a forked child: what the parent has imported
    and compiled, every child has for free, but what only a child loads (SciPy's lazily
    imported modules, numba's cached kernels) each child would load again, seconds on a busy
    machine, counted against its timeout. The built-ins are trusted; the record's source is
    run within the timeout (``SIGALRM``) and any failure here is left for the test to report.
    """
    if id(study.plan) in _WARM:
        return
    _WARM.add(id(study.plan))
    import dataclasses
    import warnings

    from ..analyzers.registry import is_builtin

    try:
        names = [k for k, an in zip(study.plan.names, study.plan.analyzers, strict=False) if is_builtin(an)]
        if not names:
            return
        sub = AnalysisPlan.build(names, {k: dataclasses.asdict(study.plan.params[k]) for k in names},
                                 table=study.plan.registry)
        with warnings.catch_warnings(), deadline(study.timeout):
            warnings.simplefilter("ignore")
            sub.run(study.source.load(spec))
    except (Exception, TestTimeout):  # noqa: BLE001 - the test itself reports what fails
        pass


class _Reporting(dict):
    """The child's ``current`` (stage, analyzer): each change is sent to the parent with the metrics so far."""

    def __init__(self, conn, res: TestResult):
        super().__init__()
        self.conn, self.res = conn, res

    def _send(self) -> None:
        try:
            self.conn.send(("running", dict(self), dict(self.res.metrics)))
        except (OSError, ValueError):  # the parent is gone: nothing to tell
            pass

    def __setitem__(self, key, value):
        super().__setitem__(key, value)
        self._send()

    def pop(self, key, *default):
        out = super().pop(key, *default)
        self._send()
        return out


def _execute_isolated(study: Study, spec: TestSpec, res: TestResult, want_figures: bool) -> TestResult:
    """Run one test in a forked child the parent kills at the deadline, or on Ctrl-C/SIGTERM.

    A third-party analyzer cannot swallow either: the deadline is kept by this (parent)
    process, outside the analyzer's frame, and the child ignores SIGINT (the parent, which
    gets it, kills the child). What the child computed before it was killed (the metrics of
    the analyzers that completed) is kept.
    """
    import faulthandler
    import os
    import pickle
    import tempfile
    import traceback
    from multiprocessing.connection import Pipe

    _warm_up(study, spec)
    rx, tx = Pipe(duplex=False)
    stack = tempfile.TemporaryFile()  # where the child's stack is dumped at the deadline (faulthandler, from C)
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # the child: the test, its result through the pipe, then out without any cleanup
        code = 0
        try:
            rx.close()
            faulthandler.register(signal.SIGUSR1, file=stack, all_threads=False)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            from .locks import die_with_parent

            die_with_parent(parent)
            _execute(study, spec, res, want_figures, _Reporting(tx, res))
            tx.send(("done", res))
        except BaseException as exc:  # noqa: BLE001 - reported to the parent, which records it
            code = 1
            try:
                tx.send(("crashed", f"{type(exc).__name__}: {exc}",
                         "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))))
            except BaseException:  # noqa: BLE001
                pass
        finally:
            os._exit(code)
    tx.close()
    t0 = time.perf_counter()
    current: dict = {}
    timeout = study.timeout
    end = None if not timeout else time.monotonic() + float(timeout)
    done = None
    try:
        while done is None:
            left = None if end is None else max(0.0, end - time.monotonic())
            if left == 0.0 or not rx.poll(left if left is not None else 1.0):
                if left is None:
                    continue
                res.tracebacks["timeout"] = _stack_of(pid, stack)
                try:  # what the child said before the deadline and was not read yet
                    while rx.poll(0):
                        msg = rx.recv()
                        if msg[0] == "running":
                            current = msg[1]
                            res.metrics.update(msg[2])
                        else:  # it finished just in time
                            done = msg
                except (EOFError, OSError, pickle.UnpicklingError):
                    pass
                break  # the deadline: the child is killed below
            try:
                msg = rx.recv()
            except (EOFError, OSError, pickle.UnpicklingError):
                done = ("crashed", "the test's process ended without a result", "")
                break
            if msg[0] == "running":
                current, metrics = msg[1], msg[2]
                res.metrics.update(metrics)
            else:
                done = msg
    finally:  # the deadline, Ctrl-C, SIGTERM, an error here: the child goes, whatever it is doing
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(pid, 0)
        rx.close()
        stack.close()
    if done is None:
        running = current.get("analyzer")
        where = f"while analyzer {running!r} was running" if running else f"while {current.get('stage', 'loading')}"
        res.errors["timeout"] = (f"exceeded the per-test timeout of {timeout:g} s {where} "
                                 f"(after {time.perf_counter() - t0:.1f} s; stopped from outside the analyzer)")
    elif done[0] == "done":
        res = done[1]
    else:
        res.errors["crash"] = f"the test's process failed: {done[1]}"
        if done[2]:
            res.tracebacks["crash"] = done[2]
    res.figures = _safe_figure_names(res)
    return res


def _stack_of(pid: int, stack) -> str:
    """The child's Python stack where it is stuck (SIGUSR1: faulthandler dumps it into ``stack``)."""
    import os

    try:
        os.kill(pid, signal.SIGUSR1)
    except ProcessLookupError:
        return ""
    size, stable = -1, 0
    for _ in range(40):  # up to 2 s: the dump is written from C, in one go
        time.sleep(0.05)
        now = os.fstat(stack.fileno()).st_size
        stable = stable + 1 if now == size and now > 0 else 0
        size = now
        if stable >= 2:
            break
    stack.seek(0)
    return "stopped at the deadline in:\n" + stack.read().decode(errors="replace")


def _safe_figure_names(res: TestResult) -> dict[str, bytes]:
    """Figure names become artifact paths: slug unsafe ones, keeping the original in ``info``."""
    from .validate import check_name

    out = {}
    for name, png in res.figures.items():
        safe = name
        if check_name("figure", name) is not None:
            safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).replace("..", "_").strip("._") or "figure"
            res.info[f"figure_name.{safe}"] = name
        out[safe] = png
    return out


def _execute(study: Study, spec: TestSpec, res: TestResult, want_figures: bool, current: dict) -> None:
    t0 = time.perf_counter()
    current["stage"] = "loading the record"
    try:
        rec = study.source.load(spec)
    except Exception as exc:
        import traceback

        res.errors["source"] = f"{type(exc).__name__}: {exc}"
        res.tracebacks["source"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        res.timings["load"] = time.perf_counter() - t0
        return
    t1 = time.perf_counter()
    res.timings["load"] = t1 - t0
    meta = rec.meta
    if "theta0" in meta:
        res.info["theta0_actual_deg"] = math.degrees(meta["theta0"])
    if meta.get("restitution_actual") is not None:
        res.info["restitution_actual"] = float(meta["restitution_actual"])
    res.info.update(meta.get("info") or {})  # a source's checks (e.g. measured-record sanity)
    current["stage"] = "analysing"
    analysis = study.plan.run(rec, metrics=res.metrics, current=current)
    t2 = time.perf_counter()
    res.timings["analysis"] = t2 - t1
    res.errors.update(analysis.errors)
    res.tracebacks.update(analysis.tracebacks)
    res.timings.update({f"analyzer.{k}": v for k, v in analysis.timings.items()})  # which analyzer is slow
    if want_figures:
        current["stage"] = "drawing figures"
        dpi = int(study.cfg.get("figures", {}).get("dpi", 110))
        for name, png in dict(meta.get("figures") or {}).items():  # figures a source asks to log
            res.figures[name.removesuffix(".png")] = bytes(png)
        for name, factory in analysis.figures().items():
            try:
                res.figures[name] = _png(factory, dpi)
            except Exception as exc:  # a figure must never lose the numbers
                res.info[f"figure_error.{name}"] = f"{type(exc).__name__}: {exc}"
        res.info["figure_code"] = figure_code_version()
    res.timings["figures"] = time.perf_counter() - t2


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


def reusable(hit: TestResult, study: Study, *, want_figures: bool) -> bool:
    """Whether a cached result stands (its key already covers the record and the analyzers).

    A failed test is retried when ``retry_failed`` is set, or when the timeout changed and it
    failed past loading (a timeout or an analyzer exception); a successful test whose figures
    are wanted is redone when it has none or they were drawn by other figure code.

    Parameters
    ----------
    hit : TestResult
        The cached result.
    study : Study
        The job.
    want_figures : bool
        Whether the test's figures are wanted.
    """
    if not hit.ok:
        if study.cfg.get("retry_failed"):
            return False
        past_loading = set(hit.errors) != {"source"}
        return not (past_loading and hit.info.get("timeout_s", DEFAULT_TIMEOUT) != study.timeout)
    if want_figures:
        return bool(hit.figures) and hit.info.get("figure_code") == figure_code_version()
    return True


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
        from ..errors import SourceError

        raise SourceError(f"source {study.source.name!r}: no tests found for case {study.case!r}")
    fig_on = bool(c.get("figures", {}).get("enabled", True)) and bool(c.get("figures", {}).get("per_angle", True))
    first = {}
    for i, s in enumerate(specs):
        first.setdefault(s.theta0_deg, i)
    figures_for = set(first.values()) if fig_on else set()
    workers = max(1, int(c.get("workers", 1)))
    progress = bool(c.get("progress", True))
    pool = JobPool(c, workers) if workers > 1 else None  # one pool for the tests and both curves
    try:
        results, cached = run_batch(study, specs, store, force=bool(c.get("force")), desc=study.case,
                                     figures_for=figures_for, pool=pool, batch="tests", progress=progress)
        t_tests = time.perf_counter()
        from .curves import curve_specs, curve_study, measured_curve_study

        curve: list[TestResult] = []
        curve_measured: list[TestResult] = []
        if c.get("figures", {}).get("enabled", True) and int(c.get("figures", {}).get("curve_points", 24)) > 0:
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
