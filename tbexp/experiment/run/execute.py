"""One test: its record loaded and analysed within the per-test timeout, every failure recorded.

A test whose plan has a third-party analyzer runs in a forked child the parent kills at the
deadline (:func:`execute_test`); :func:`reusable` says whether a cached result stands.
"""

from __future__ import annotations

import io
import math
import re
import signal
import threading
import time
from contextlib import contextmanager, suppress
from typing import NoReturn

from ...analyzers.pipeline import AnalysisPlan
from ...sources.base import TestSpec
from ..cache.fingerprint import figure_code_version
from ..cache.results import TestResult
from .study import DEFAULT_TIMEOUT, Study

__all__ = ["execute_test", "reusable", "deadline", "TestTimeout"]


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

    from ...analyzers.registry import is_builtin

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
        with suppress(OSError, ValueError):  # the parent is gone: nothing to tell
            self.conn.send(("running", dict(self), dict(self.res.metrics)))

    def __setitem__(self, key, value):
        super().__setitem__(key, value)
        self._send()

    def pop(self, key, *default):
        out = super().pop(key, *default)
        self._send()
        return out


def _child(study: Study, spec: TestSpec, res: TestResult, want_figures: bool, tx, stack, parent: int) -> NoReturn:
    """The forked child: the test, its result through the pipe, then out without any cleanup."""
    import faulthandler
    import os
    import traceback

    code = 0
    try:
        faulthandler.register(signal.SIGUSR1, file=stack, all_threads=False)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        from ..cache.locks import die_with_parent

        die_with_parent(parent)
        _execute(study, spec, res, want_figures, _Reporting(tx, res))
        tx.send(("done", res))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which records it
        code = 1
        with suppress(BaseException):
            tx.send(("crashed", f"{type(exc).__name__}: {exc}",
                     "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))))
    finally:
        os._exit(code)


def _follow(rx, pid: int, stack, res: TestResult, end: float | None) -> tuple[tuple | None, dict]:
    """Read the child's messages until its result, its end or the deadline: (the result or None, its stage)."""
    import pickle

    current: dict = {}
    while True:
        left = None if end is None else max(0.0, end - time.monotonic())
        if left == 0.0 or not rx.poll(left if left is not None else 1.0):
            if left is None:
                continue
            res.tracebacks["timeout"] = _stack_of(pid, stack)
            done = None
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
            return done, current  # the deadline: the child is killed by the caller
        try:
            msg = rx.recv()
        except (EOFError, OSError, pickle.UnpicklingError):
            return ("crashed", "the test's process ended without a result", ""), current
        if msg[0] != "running":
            return msg, current
        current = msg[1]
        res.metrics.update(msg[2])


def _execute_isolated(study: Study, spec: TestSpec, res: TestResult, want_figures: bool) -> TestResult:
    """Run one test in a forked child the parent kills at the deadline, or on Ctrl-C/SIGTERM.

    A third-party analyzer cannot swallow either: the deadline is kept by this (parent)
    process, outside the analyzer's frame, and the child ignores SIGINT (the parent, which
    gets it, kills the child). What the child computed before it was killed (the metrics of
    the analyzers that completed) is kept.
    """
    import os
    import tempfile
    from multiprocessing.connection import Pipe

    _warm_up(study, spec)
    rx, tx = Pipe(duplex=False)
    # where the child's stack is dumped at the deadline (faulthandler, from C)
    with tempfile.TemporaryFile() as stack:
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:
            rx.close()
            _child(study, spec, res, want_figures, tx, stack, parent)
        tx.close()
        t0 = time.perf_counter()
        timeout = study.timeout
        try:
            done, current = _follow(rx, pid, stack, res, None if not timeout else time.monotonic() + float(timeout))
        finally:  # the deadline, Ctrl-C, SIGTERM, an error here: the child goes, whatever it is doing
            with suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            rx.close()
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
    from ..config.validate import check_name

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
        dpi = int(study.cfg["figures"]["dpi"])
        for name, png in dict(meta.get("figures") or {}).items():  # figures a source asks to log
            res.figures[name.removesuffix(".png")] = bytes(png)
        for name, factory in analysis.figures().items():
            try:
                res.figures[name] = _png(factory, dpi)
            except Exception as exc:  # a figure must never lose the numbers
                res.info[f"figure_error.{name}"] = f"{type(exc).__name__}: {exc}"
        res.info["figure_code"] = figure_code_version()
    res.timings["figures"] = time.perf_counter() - t2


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
