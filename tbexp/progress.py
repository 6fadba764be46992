"""Feedback for long stretches without output: :func:`stage` and :class:`FileCountBar`.

A stretch that lasts longer than ``after`` seconds (start-up, validation, MLflow logging)
shows what is being done and for how long: a live ``tqdm`` status line on a terminal, one
line otherwise (logs stay readable). A stage also tags an exception escaping it with the
stage's name (``exc.tbexp_stage``), so the command can tell "could not start" from a
failure after the tests.

Examples
--------
>>> from tbexp.progress import stage
>>> with stage("prepare", "validating the config", enabled=False):
...     x = 1 + 1
>>> try:
...     with stage("prepare", "validating", enabled=False):
...         raise ValueError("repeats: must be at least 1")
... except ValueError as exc:
...     exc.tbexp_stage
'prepare'
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

__all__ = ["stage", "Status", "FileCountBar"]


class _Background(threading.Thread):
    """A daemon thread that refreshes something every ``interval`` s until :meth:`stop`."""

    #: s to wait for the thread's last refresh when stopped
    join_timeout = 2.0

    def __init__(self, interval: float):
        super().__init__(daemon=True)
        self.interval = interval
        self.done = threading.Event()

    def stop(self) -> None:
        """End the thread (after its last refresh); idempotent."""
        self.done.set()
        if self.is_alive():
            self.join(timeout=self.join_timeout)
        else:
            self._not_running()

    def _not_running(self) -> None:
        """What :meth:`stop` does when the thread never ran or has ended."""


class Status(_Background):
    """A status line ``tbexp: DESC … elapsed`` shown after ``after`` s, refreshed until :meth:`stop`."""

    def __init__(self, desc: str, after: float, interval: float = 0.5):
        super().__init__(interval)
        self.desc, self.after = desc, after
        self.started = time.time()

    def run(self) -> None:
        if self.done.wait(self.after):
            return
        stream = sys.stderr
        if not getattr(stream, "isatty", lambda: False)():
            print(f"tbexp: {self.desc}…", file=stream, flush=True)
            return
        from tqdm.auto import tqdm

        bar = tqdm(total=None, desc=f"tbexp: {self.desc}", bar_format="{desc} … {elapsed}", leave=False,
                   file=stream, initial=0)
        bar.start_t = self.started  # the elapsed time of the whole stretch, not of the status line
        try:
            while not self.done.wait(self.interval):
                bar.refresh()
        finally:
            bar.close()


@contextmanager
def stage(name: str, desc: str, *, enabled: bool = True, after: float = 2.0) -> Iterator[None]:
    """Show ``desc`` if the enclosed stretch lasts longer than ``after`` s; tag errors with ``name``.

    Parameters
    ----------
    name : str
        The stage's name, set as ``tbexp_stage`` on an exception escaping it (unless set).
    desc : str
        What is being done, for the user ("logging case2 to MLflow").
    enabled : bool
        Show nothing when False (the ``progress`` config key).
    after : float
        Seconds of silence before the status appears.
    """
    status = Status(desc, after) if enabled else None
    if status is not None:
        status.start()
    try:
        yield
    except BaseException as exc:
        if getattr(exc, "tbexp_stage", None) is None:
            with suppress(AttributeError):  # exceptions with __slots__
                exc.tbexp_stage = name  # type: ignore[attr-defined]
        raise
    finally:
        if status is not None:
            status.stop()


class FileCountBar(_Background):
    """An overall bar over jobs that each leave a file when done (any launcher, any process).

    Parameters
    ----------
    root : pathlib.Path
        The folder the jobs write into (a Hydra sweep dir).
    pattern : str
        Glob of a finished job's file below ``root``.
    total : int or None
        Number of jobs, if known.
    accept : callable, optional
        ``accept(path) -> bool``: whether a file belongs to this launch.
    """

    def __init__(self, root: Path, pattern: str, total: int | None, *, accept: Callable[[Path], bool] | None = None,
                 desc: str = "jobs", interval: float = 1.0, enabled: bool = True):
        super().__init__(interval)
        self.root, self.pattern, self.total, self.accept = Path(root), pattern, total, accept
        self.desc, self.enabled = desc, enabled
        self.count = 0

    def _count(self) -> int:
        files = self.root.glob(self.pattern) if self.root.is_dir() else []
        return sum(1 for f in files if self.accept is None or self.accept(f))

    def run(self) -> None:
        if not self.enabled:
            return
        from tqdm.auto import tqdm

        bar = tqdm(total=self.total, desc=self.desc, unit="job", file=sys.stderr, leave=True, position=0)
        try:
            while True:
                finished = self.done.wait(self.interval)
                n = self._count()
                if finished:
                    bar.n = self.count = max(n, self.count)  # shown once, by close()
                    break
                if n > self.count:
                    bar.update(n - self.count)
                    self.count = n
        finally:
            bar.close()

    join_timeout = 10.0

    def _not_running(self) -> None:
        self.count = self._count()

