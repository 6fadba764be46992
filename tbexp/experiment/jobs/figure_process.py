"""Fig. 4 of each job drawn in one long-lived helper process, in parallel with the parent.

Matplotlib's first figure in a process costs about 0.7 s (its imports, the fonts, the
mathtext parser of the log-axis labels) against about 0.3 s for a Fig. 4 after it, and a
job's Fig. 4 used to be drawn by the parent after its tests, before its logging. Now:

- the first job that draws a figure starts one helper process (forked on Linux), which
  draws a throw-away figure at once: matplotlib's first-figure cost is paid on the other
  core while the parent runs the job's tests;
- after the tests the parent hands the figure's data (plain rows) to the helper and writes
  the job's runs; it waits for the PNG only when it logs it, as the last artifact of the
  case run (:func:`tbexp.experiment.jobs.job.run_job` counts that wait in ``case_figures``);
- the helper lives on for the next jobs of the sweep (and the sweep summary's figure);
- a figure that raises is reported (the job's runs are kept, the PNG is missing); a helper
  that died or cannot be reached is replaced by drawing in the parent.

The helper ignores Ctrl-C (the parent handles it and tears it down) and dies with its parent.

Examples
--------
>>> from tbexp.experiment.jobs.figure_process import FigureProcess
>>> fp = FigureProcess()
>>> fp.started
False
>>> fp.close()
"""

from __future__ import annotations

import importlib
import io
import multiprocessing
import multiprocessing.util
import os
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any

from ..config.schema import FiguresConfig

__all__ = ["FigureProcess", "PendingFigure", "draw_png", "figure_process", "close_figure_process", "FIGURES"]

#: seconds to wait for one figure from the helper before drawing it here instead (it takes < 1 s)
TIMEOUT = 300.0

#: the figures the helper draws: kind -> (module, factory returning a matplotlib Figure)
FIGURES = {"tb_energy": ("tbexp.figures.tb", "tb_energy_figure")}


def draw_png(kind: str, dpi: int, kwargs: dict[str, Any]) -> bytes:
    """PNG bytes of the figure ``kind`` drawn from ``kwargs`` (in whichever process calls it).

    Parameters
    ----------
    kind : str
        A key of :data:`FIGURES`.
    dpi : int
        Resolution.
    kwargs : dict
        The factory's keyword arguments.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    module, name = FIGURES[kind]
    fig = getattr(importlib.import_module(module), name)(**kwargs)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _child_init(parent: int) -> None:
    from ..cache.locks import die_with_parent

    die_with_parent(parent)  # never outlive the job that started it
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent tears down
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's SIGTERM-as-Ctrl-C handler


def _child_warm_up(dpi: int) -> float:
    """Draw a small Fig. 4 (log axes, mathtext labels, legend) and throw it away; its seconds."""
    t0 = time.perf_counter()
    rows = [{"theta0_deg": 5.0, "input_energy_mean": e, "input_energy_std": 0.0, "bandwidth_mean": 0.3,
             "bandwidth_std": 0.01, "storage_time_mean": 3.0, "storage_time_std": 0.1,
             "tb_product_normalized_mean": 1.0, "tb_product_normalized_std": 0.05} for e in (1e-3, 1e-2, 1e-1)]
    curve = [{"input_energy": e, "bandwidth": 0.3, "storage_time": 3.0, "tb_product_normalized": 1.0}
             for e in (1e-3, 1e-1)]
    draw_png("tb_energy", dpi, {"cases": {"case1": {"rows": rows, "curve": curve, "curve_measured": curve}},
                                "title": "warm-up"})
    return time.perf_counter() - t0


def _child_draw(kind: str, dpi: int, kwargs: dict[str, Any]) -> tuple[bool, Any]:
    """``(True, png)``, or ``(False, "Type: message")`` when the figure raised (not a helper failure)."""
    try:
        return True, draw_png(kind, dpi, kwargs)
    except Exception as exc:
        return False, f"{type(exc).__name__}: {exc}"


class PendingFigure:
    """A figure being drawn in the helper: :meth:`result` waits for its PNG.

    ``waited`` is the time the caller spent in :meth:`result` (the parent's share of the figure).

    Parameters
    ----------
    kind, dpi, kwargs
        As in :func:`draw_png`.
    future : concurrent.futures.Future, optional
        The helper's answer; ``None`` draws in this process on :meth:`result`.
    """

    def __init__(self, kind: str, dpi: int, kwargs: dict[str, Any], future: Future | None) -> None:
        self.kind, self.dpi, self.kwargs, self._future = kind, dpi, kwargs, future
        self.waited = 0.0
        self.error: str | None = None
        self._png: bytes | None = None
        self._done = False

    def result(self) -> bytes | None:
        """The PNG, or ``None`` when the figure raised (:attr:`error` says why).

        A helper that died or could not take the data is replaced by drawing here.
        """
        if self._done:
            return self._png
        t0 = time.perf_counter()
        try:
            ok, got = self._future.result(timeout=TIMEOUT) if self._future is not None else _child_draw(
                self.kind, self.dpi, self.kwargs)
        except Exception:  # the helper, not the figure (it died, hangs, or refused the data): draw here
            ok, got = _child_draw(self.kind, self.dpi, self.kwargs)
        finally:
            self.waited += time.perf_counter() - t0
        self._done = True
        if ok:
            self._png = got
        else:
            self.error = got
        return self._png


    def png(self) -> bytes:
        """The PNG; raises when the figure raised (a factory for :func:`tbexp.tracking.write_artifacts`).

        Raises
        ------
        RuntimeError
            Naming the figure and its error.
        """
        png = self.result()
        if png is None:
            raise RuntimeError(f"figure {self.kind!r} failed: {self.error}")
        return png


class FigureProcess:
    """One helper process that draws figures (started on first use, reused by later jobs)."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self._pid = os.getpid()

    @property
    def started(self) -> bool:
        """Whether the helper exists (in this process: a forked child does not inherit it)."""
        return self._pool is not None and self._pid == os.getpid()

    def start(self, dpi: int = FiguresConfig.dpi) -> None:
        """Start the helper if needed; it draws a throw-away figure at once (matplotlib's first-figure cost).

        Parameters
        ----------
        dpi : int
            Resolution of the warm-up figure (the fonts are loaded at this size).
        """
        if self.started:
            return
        try:
            ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_child_init,
                                             initargs=(os.getpid(),))
            self._pid = os.getpid()
            self._pool.submit(_child_warm_up, int(dpi))
            # a multiprocessing child (a joblib/loky worker) joins its children at exit before the
            # interpreter's shutdown stops this pool: stop it first, in a finalizer (those of priority
            # >= 0 run before the joins) that runs before the queues' own (priority 10) close them
            multiprocessing.util.Finalize(None, self.close, exitpriority=100)
        except Exception:  # no helper (e.g. no processes allowed): figures are drawn here
            self._pool = None

    def submit(self, kind: str, dpi: int, **kwargs: Any) -> PendingFigure:
        """Hand one figure to the helper (drawn here later if there is none).

        Parameters
        ----------
        kind, dpi : str, int
            The figure and its resolution, as for :func:`draw_png`.
        **kwargs
            The factory's keyword arguments (plain data: they are pickled).

        Returns
        -------
        PendingFigure
            Its :meth:`~PendingFigure.result` is the PNG.
        """
        future = None
        pool = self._pool if self.started else None
        if pool is not None:
            try:
                future = pool.submit(_child_draw, kind, int(dpi), kwargs)
            except Exception:  # a broken helper: draw here
                future = None
        return PendingFigure(kind, int(dpi), kwargs, future)

    def close(self, *, kill: bool = False) -> None:
        """Stop the helper: after its current figure, or at once with ``kill`` (Ctrl-C, an error).

        Parameters
        ----------
        kill : bool
            Kill the process instead of letting it finish.
        """
        pool, self._pool = self._pool, None
        if pool is None or self._pid != os.getpid():
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=not kill, cancel_futures=True)
        if kill:
            for p in procs:
                try:
                    p.kill()
                    p.join(timeout=600)
                except (OSError, ValueError, AttributeError, AssertionError):
                    pass


_PROCESS = FigureProcess()


def figure_process() -> FigureProcess:
    """This process's helper (one per process; a forked child gets a new one on first use)."""
    global _PROCESS
    if _PROCESS._pid != os.getpid():
        _PROCESS = FigureProcess()
    return _PROCESS


def close_figure_process(*, kill: bool = False) -> None:
    """Stop this process's helper, if any.

    Parameters
    ----------
    kill : bool
        As in :meth:`FigureProcess.close`.
    """
    figure_process().close(kill=kill)
