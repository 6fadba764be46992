"""The process pool of one job (``workers > 1``): started once, after the parent warmed up.

Measured on the paper's study (docs/sweeps.md): a pool per batch of tests (the tests, the
model curve, the curve as measured) in every job, each worker loading numba's cached
kernels and the lazily imported scipy modules on its first test, cost about 2–3 s of
worker time per worker per pool, more than the tests themselves. So:

- one pool per job, shared by its three batches (:class:`JobPool`); a worker builds each
  batch's :class:`~tbexp.experiment.run.study.Study` once, from the job's config;
- with the ``fork`` start method (Linux), the runner computes the first pending test in
  the parent before the pool starts (:meth:`JobPool.wants_warm_up`): the workers are
  forked with its imports and compiled kernels already loaded, so none of them pays for
  them again.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import signal
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

__all__ = ["JobPool", "BATCHES", "run_batch"]

#: the batches of one job, each a :class:`~tbexp.experiment.run.study.Study` derived from its config
BATCHES = ("tests", "curve", "curve_measured")

_WORKER: dict[str, Any] = {}


def _worker_init(cfg: dict, parent: int) -> None:
    import warnings

    from ..cache.locks import die_with_parent

    die_with_parent(parent)  # no orphan computes on after its job was killed
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent tears down
    warnings.filterwarnings("ignore", message="tbexp: ", category=RuntimeWarning)  # the parent warned once
    _WORKER.clear()
    _WORKER["cfg"] = cfg


def _study(batch: str):
    """The worker's study of ``batch``, built on first use (as the parent built it)."""
    if batch not in _WORKER:
        from .curves import curve_study, measured_curve_study
        from .study import prepare

        if "tests" not in _WORKER:
            _WORKER["tests"] = prepare(_WORKER["cfg"], preflight=False)
        base = _WORKER["tests"]
        if batch == "tests":
            pass
        elif batch == "curve":
            _WORKER[batch] = curve_study(base)
        elif batch == "curve_measured":
            _WORKER[batch] = measured_curve_study(base)
        else:
            raise ValueError(f"unknown batch {batch!r}; expected one of {BATCHES}")
    return _WORKER[batch]


def _worker_run(batch: str, spec: Any, want_figures: bool):
    from .execute import execute_test

    return execute_test(_study(batch), spec, want_figures=want_figures)


class JobPool:
    """A lazily started process pool for the tests of one job.

    Parameters
    ----------
    cfg : dict
        The job's resolved config (each worker prepares its studies from it).
    workers : int
        Number of worker processes.

    Examples
    --------
    >>> pool = JobPool({"workers": 2}, 2)
    >>> pool.started
    False
    >>> pool.close()
    """

    def __init__(self, cfg: dict, workers: int) -> None:
        self.cfg = cfg
        self.workers = int(workers)
        self._pool: ProcessPoolExecutor | None = None

    @property
    def started(self) -> bool:
        """Whether the worker processes exist."""
        return self._pool is not None

    def wants_warm_up(self) -> bool:
        """Whether the caller should run one test in this process first (not started yet, ``fork``).

        Returns
        -------
        bool
            True when the workers will be forked from this process, so what the first test
            imports and compiles here is theirs for free.
        """
        return self._pool is None and multiprocessing.get_start_method() == "fork"

    def submit(self, batch: str, spec: Any, want_figures: bool) -> Future:
        """Run one test of ``batch`` (one of :data:`BATCHES`) in a worker.

        Parameters
        ----------
        batch : str
            Which study of the job the test belongs to.
        spec : TestSpec
            The test.
        want_figures : bool
            Whether to draw its figures.

        Returns
        -------
        concurrent.futures.Future
            Resolves to the test's :class:`~tbexp.experiment.cache.results.TestResult`.
        """
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init,
                                             initargs=(self.cfg, os.getpid()))
        return self._pool.submit(_worker_run, batch, spec, want_figures)

    def kill(self) -> None:
        """Stop the workers now (Ctrl-C, SIGTERM, an error): not after their current tests."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                p.kill()
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
                p.join(timeout=600)

    def close(self) -> None:
        """Shut the pool down, waiting for its workers to exit."""
        pool, self._pool = self._pool, None
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def run_batch(study: Any, specs: list, store: Any, *, force: bool, desc: str,
               figures_for: set[int], pool: JobPool | None, batch: str, progress: bool) -> tuple[list, int]:
    """Run ``specs`` (cached ones reused), in this process or in ``pool``; results in ``specs`` order.

    Each result is put in ``store`` the moment it completes. With a pool not started yet
    (``fork``), the first pending test runs here first (:meth:`JobPool.wants_warm_up`).

    Parameters
    ----------
    study : Study
        The batch's study.
    specs : list of TestSpec
        The tests.
    store : ResultStore
        The result cache.
    force : bool
        Recompute cached tests.
    desc : str
        The progress bar's label.
    figures_for : set of int
        Indices of the tests whose figures are wanted.
    pool : JobPool or None
        The job's worker pool (``None``: every test in this process).
    batch : str
        Which of :data:`BATCHES` ``study`` is (how a worker rebuilds it).
    progress : bool
        Show the progress bar.

    Returns
    -------
    results : list of TestResult
        In ``specs`` order.
    cached : int
        How many came from the cache.
    """
    from tqdm.auto import tqdm

    from .execute import execute_test, reusable

    out: list[Any] = [None] * len(specs)
    todo = []
    cached = 0
    for i, spec in enumerate(specs):
        hit = None if force else store.get(study.test_key(spec))
        if hit is not None and reusable(hit, study, want_figures=i in figures_for):
            # reused: its stage timings were spent by the run that computed it, not by this one
            # (the job's timings line sums this run's work only)
            out[i] = dataclasses.replace(hit, timings={})
            cached += 1
        else:
            todo.append(i)
    bar = tqdm(total=len(specs), initial=cached, desc=desc, unit="test", disable=not progress, leave=True)

    def here(i: int) -> None:
        r = execute_test(study, specs[i], want_figures=i in figures_for)
        store.put(r)  # kept the moment it completes, whatever happens next
        out[i] = r
        bar.update(1)

    try:
        if pool is not None and pool.wants_warm_up() and len(todo) > 2:
            here(todo.pop(0))  # the workers are forked with what this test imported and compiled
        if pool is not None and len(todo) > 1:
            from concurrent.futures import as_completed

            try:
                futs = {pool.submit(batch, specs[i], i in figures_for): i for i in todo}
                for fut in as_completed(futs):
                    i = futs[fut]
                    r = fut.result()
                    store.put(r)
                    out[i] = r
                    bar.update(1)
            except BaseException:
                pool.kill()  # Ctrl-C, SIGTERM, a full disk: stop the workers now, not after their tests
                raise
        else:
            for i in todo:
                here(i)
    finally:
        bar.close()
    return [r for r in out if r is not None], cached
