"""The tracking layer's contract: plain data in, a tracker protocol, and a tracker that does nothing.

Nothing here imports MLflow or anything of :mod:`tbexp.experiment`: a job hands the tracker
*plain data* (names, tags, params, metrics, step-indexed series, artifacts as text, PNG
bytes or figure factories, datasets) and the tracker decides how to store it.

- :class:`RunLog` — one run to log (its children reference it by ``key``);
- :class:`DatasetLog` — a dataset used by a run (``mlflow.log_input``);
- :class:`JobLog` — the runs of one job (a case run and its descendants), logged in bulk;
- :class:`Tracker` — what every tracker offers; :class:`NullTracker` — tracking disabled
  (no ``None`` checks at the call sites).

Run status: a run opened with :meth:`Tracker.run` is closed ``FINISHED`` on success,
``FAILED`` on an exception and ``KILLED`` on ``KeyboardInterrupt`` / ``SystemExit``
(SIGTERM is turned into ``KeyboardInterrupt`` by :func:`sigterm_as_interrupt`), never
left ``RUNNING``.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

__all__ = [
    "Artifact",
    "RunLog",
    "DatasetLog",
    "JobLog",
    "RunHandle",
    "Tracker",
    "NullTracker",
    "run_status",
    "sigterm_as_interrupt",
    "csv_text",
]

#: An artifact's content: text, PNG bytes, a matplotlib Figure, or a zero-argument factory of one of those.
Artifact = str | bytes | Any | Callable[[], Any]


@dataclass
class DatasetLog:
    """A dataset a run used (logged with ``mlflow.log_input``).

    ``digest`` identifies the content (a hash of the simulated-source spec, or of the input
    files' SHA-256); ``source`` says where it lives (a folder, or ``simulated:<case>``).
    """

    name: str
    digest: str
    source_type: str  # "code" (simulated) | "local" (files)
    source: str
    profile: Mapping[str, Any] = field(default_factory=dict)
    schema: Mapping[str, Any] = field(default_factory=dict)
    context: str = "evaluation"


@dataclass
class RunLog:
    """One run: identity, what it carries and how it ended.

    ``parent`` is the ``key`` of another run in the same :class:`JobLog`; ``None`` puts the
    job's root under the job's parent run (a sweep) and any other run at the top level. ``series`` holds step-indexed
    metrics (``{name: [(step, value), …]}``); ``metrics`` single values (step 0).
    Times are seconds since the epoch.
    """

    key: str
    name: str
    parent: str | None = None
    tags: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    series: dict[str, list[tuple[int, float]]] = field(default_factory=dict)
    artifacts: dict[str, Artifact] = field(default_factory=dict)
    datasets: list[DatasetLog] = field(default_factory=list)
    status: str = "FINISHED"
    start_time: float | None = None
    end_time: float | None = None


@dataclass
class JobLog:
    """The runs of one job; ``runs[0]`` is the root (the case run), the others descend from it.

    ``job_key`` makes logging idempotent: a tracker that finds a complete root with the same
    key under the same parent reuses it instead of logging the job twice.
    """

    job_key: str
    runs: list[RunLog]

    @property
    def root(self) -> RunLog:
        return self.runs[0]


class RunHandle(Protocol):
    """An open run: what the body of :meth:`Tracker.run` may log into it."""

    run_id: str | None

    def log(self, metrics: Mapping[str, float] | None = None, params: Mapping[str, Any] | None = None,
            tags: Mapping[str, Any] | None = None) -> None:
        """Add metrics, params and tags to the run.

        Parameters
        ----------
        metrics : mapping of str to float, optional
            Metric values (step 0).
        params : mapping of str to Any, optional
            Params (stringified, cut to MLflow's length limit).
        tags : mapping of str to Any, optional
            Tags (stringified).
        """

    def log_artifacts(self, artifacts: Mapping[str, Artifact]) -> None:
        """Upload files to the run.

        Parameters
        ----------
        artifacts : mapping of str to Artifact
            ``{path in the run: text, PNG bytes, a Figure or a factory of one}``.
        """


class Tracker(Protocol):
    """What the experiment layer asks of a tracker."""

    uri: str
    enabled: bool

    def run(self, name: str, tags: Mapping[str, Any] | None = None, *, parent: str | None = None,
            start_time: float | None = None, run_id: str | None = None) -> Any:
        """A context manager yielding a :class:`RunHandle`; closes the run with its status.

        Parameters
        ----------
        name : str
            The run's name.
        tags : mapping of str to Any, optional
            Its tags.
        parent : str, optional
            The parent run's id.
        start_time : float, optional
            Unix time the work started (default: now).
        run_id : str, optional
            Reopen this run instead of creating one.
        """

    def find_job(self, job_key: str, parent: str | None, *, force: bool = False) -> str | None:
        """The run id of a complete job with this key under ``parent`` (``None``: log it).

        Parameters
        ----------
        job_key : str
            The job's key.
        parent : str or None
            The sweep run the job belongs to (``None``: top level).
        force : bool
            Never reuse: delete a logged job with this key and return ``None``.
        """

    def log_job(self, job: JobLog, *, parent: str | None = None, force: bool = False,
                root_run_id: str | None = None, late_artifacts: Any = None) -> str | None:
        """Log every run of a job in bulk; the root's run id.

        Parameters
        ----------
        job : JobLog
            The job's runs, root first.
        parent : str, optional
            The sweep run the root goes under.
        force : bool
            Replace a logged job with the same key.
        root_run_id : str, optional
            The root run, already opened by :meth:`run`.
        late_artifacts : callable, optional
            Called once everything else is written, before the job is marked complete; returns
            more artifacts of the root (``{path: content}``), e.g. figures drawn meanwhile.
        """

    def find_sweep(self, sweep_key: str) -> str | None:
        """The active sweep run with this key, if any.

        Parameters
        ----------
        sweep_key : str
            The sweep's key (:func:`tbexp.experiment.jobs.callbacks.sweep_key`).
        """

    def get_tag(self, run_id: str, key: str) -> str | None:
        """A tag of a run (``None`` when unset).

        Parameters
        ----------
        run_id : str
            The run.
        key : str
            The tag.
        """

    def get_status(self, run_id: str) -> str:
        """The run's status (``RUNNING``, ``FINISHED``, ``FAILED``, ``KILLED``).

        Parameters
        ----------
        run_id : str
            The run.
        """

    def set_run_status(self, run_id: str, status: str) -> None:
        """End a run with ``status``.

        Parameters
        ----------
        run_id : str
            The run.
        status : str
            ``FINISHED``, ``FAILED`` or ``KILLED``.
        """


class _NullHandle:
    run_id = None

    def log(self, metrics=None, params=None, tags=None) -> None:
        pass

    def log_artifacts(self, artifacts) -> None:
        pass


class NullTracker:
    """Tracking disabled: every call is accepted and does nothing."""

    uri = "none"
    enabled = False

    @contextmanager
    def run(self, name, tags=None, *, parent=None, start_time=None, run_id=None) -> Iterator[_NullHandle]:
        yield _NullHandle()

    def find_job(self, job_key, parent, *, force=False):
        return None

    def log_job(self, job, *, parent=None, force=False, root_run_id=None, late_artifacts=None):
        return None

    def find_sweep(self, sweep_key):
        return None

    def get_tag(self, run_id, key):
        return None

    def get_status(self, run_id):
        return "FINISHED"

    def set_run_status(self, run_id, status):
        pass

    def supersede(self, old_run_id, new_run_id):
        pass


def run_status(exc: BaseException | None) -> str:
    """The MLflow status a run ends with after ``exc`` (``None``: success).

    Parameters
    ----------
    exc : BaseException or None
        How the run's work ended.

    Returns
    -------
    str
        ``FINISHED`` (``None``), ``KILLED`` (an interrupt) or ``FAILED``.
    """
    if exc is None:
        return "FINISHED"
    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
        return "KILLED"
    return "FAILED"


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises ``KeyboardInterrupt`` (so runs close as KILLED).

    Only in the main thread and only when SIGTERM has its default action (a handler someone
    else installed is left alone).
    """
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGTERM) != signal.SIG_DFL:
        yield
        return

    def on_term(signum, frame):
        raise KeyboardInterrupt("SIGTERM")

    signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)



def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """Rows (dicts) as CSV text, columns in order of first appearance ("" for no rows).

    Parameters
    ----------
    rows : sequence of mapping of str to Any
        The rows.
    """
    import csv
    import io

    if not rows:
        return ""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()
