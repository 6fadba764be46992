"""No orphans, no double writers: per-store job locks, workers that die with their parent.

- :func:`job_lock`: a lock file per (store, job) under ``runs_dir/locks``, held with
  ``flock`` for as long as the job runs and logs, and holding the PID of its owner. The
  kernel releases it the moment the owner dies (kill -9 included), so a lock never goes
  stale and no clock is involved; a rerun of a job that a live process still holds waits
  (``lock_wait`` seconds) or refuses with a message naming that process.
- :func:`die_with_parent`: a worker process (the ``workers=N`` pool, the joblib/loky
  launcher's workers) gets SIGKILL when its parent dies (Linux ``PR_SET_PDEATHSIG``), and a
  watchdog thread covers the rest (the parent thread's exit, other platforms).
- :func:`sigterm_as_interrupt`: SIGTERM raises :class:`KeyboardInterrupt` in the main
  process, so a terminated job tears down its pool and closes its runs like Ctrl-C.

Examples
--------
>>> import tempfile
>>> from tbexp.experiment.cache.locks import job_lock, lock_holder
>>> with tempfile.TemporaryDirectory() as d:
...     with job_lock(d, "sqlite:///x.db", "0123abcd") as f:
...         lock_holder(f)["pid"] == os.getpid()
True
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import json
import logging
import os
import signal
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ...errors import JobBusy, StoreError

__all__ = ["job_lock", "lock_file", "lock_holder", "die_with_parent", "sigterm_as_interrupt", "interrupts_as_keyboard_interrupt",
           "in_worker_process", "RECEIVED"]

log = logging.getLogger("tbexp")

_PR_SET_PDEATHSIG = 1


def lock_file(runs_dir: str | Path, store: str, job_key: str) -> Path:
    """``<runs_dir>/locks/<store hash>/<job key>.lock``.

    Parameters
    ----------
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder.
    store : str
        The tracking store's URI (or ``no-tracking``).
    job_key : str
        The job's key (:attr:`~tbexp.experiment.run.study.Study.job_key`).
    """
    return Path(runs_dir) / "locks" / hashlib.sha256(store.encode()).hexdigest()[:16] / f"{job_key}.lock"


def lock_holder(path: str | Path) -> dict:
    """What the lock file says about its holder (``{}`` when empty or unreadable).

    Parameters
    ----------
    path : str or pathlib.Path
        The lock file.
    """
    try:
        return json.loads(Path(path).read_text() or "{}")
    except (OSError, ValueError):
        return {}


@contextmanager
def job_lock(runs_dir: str | Path, store: str, job_key: str, *, wait: float = 0.0,
             label: str = "") -> Iterator[Path]:
    """Hold the lock of one job on one store for the body; wait up to ``wait`` s for a live holder.

    Parameters
    ----------
    runs_dir, store : str or pathlib.Path, str
        As in :func:`lock_file`.
    job_key : str
        The job's key, or a name for another critical section (``store-init``).
    wait : float
        Seconds to wait for a live holder (0: refuse at once).
    label : str
        What the error message calls the job.

    Raises
    ------
    JobBusy
        When another live process still holds the job after ``wait`` seconds (a :class:`StoreError`).
    """
    f = lock_file(runs_dir, store, job_key)
    try:
        f.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(f, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise StoreError(f"cannot create the job lock {f}: {exc.strerror or exc}") from None
    deadline = time.monotonic() + max(0.0, float(wait))
    announced = False
    try:
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                h = lock_holder(f)
                who = f"process {h.get('pid', '?')} on {h.get('host', '?')} (since {h.get('since', '?')})"
                if time.monotonic() >= deadline:
                    raise JobBusy(
                        f"job {label or job_key[:12]} is being run and logged to {store} by {who}; lock {f}. "
                        "Wait for it to finish (lock_wait=<seconds> waits) or stop it; a rerun after it ends "
                        "resumes from the cache and logs every test once") from None
                if not announced:
                    log.warning("tbexp: job %s is held by %s; waiting up to %.0f s", label or job_key[:12], who, wait)
                    announced = True
                time.sleep(0.25)
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "store": store,
                                 "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode())
        try:
            yield f
        finally:
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def in_worker_process() -> bool:
    """True in a multiprocessing/loky child (not in the process the user started)."""
    import multiprocessing

    return multiprocessing.parent_process() is not None or multiprocessing.current_process().name != "MainProcess"


def die_with_parent(parent: int | None = None, sig: int = signal.SIGKILL, poll: float = 0.5) -> None:
    """Make this process die when its parent does (PR_SET_PDEATHSIG, plus a watchdog thread).

    If the expected parent has already gone, this process dies at once.

    Parameters
    ----------
    parent : int, optional
        The PID the caller expects as parent (default: the current parent).
    sig : int
        The signal this process gets when the parent dies.
    poll : float
        Seconds between the watchdog's checks.
    """
    parent = os.getppid() if parent is None else int(parent)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os.kill(os.getpid(), sig)

    def watch() -> None:
        while True:
            time.sleep(poll)
            if os.getppid() != parent:
                os.kill(os.getpid(), sig)

    threading.Thread(target=watch, name="tbexp-parent-watchdog", daemon=True).start()


#: the signals received by this process (SIGINT, SIGTERM): an interrupt is never lost, even
#: when the KeyboardInterrupt it raises is swallowed (a ``__del__``, a library's broad except)
RECEIVED: list[int] = []


def _raise_interrupt(signum, frame):
    RECEIVED.append(signum)
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


def interrupts_as_keyboard_interrupt() -> None:
    """In the main thread: SIGINT and SIGTERM raise KeyboardInterrupt and are remembered in :data:`RECEIVED`."""
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) in (signal.default_int_handler, _raise_interrupt):
        signal.signal(signal.SIGINT, _raise_interrupt)
    sigterm_as_interrupt()


def _submitit_bypass(handler) -> bool:
    """Whether ``handler`` is submitit's ``bypass`` (a submitit job ignores SIGTERM, see below)."""
    owner = getattr(handler, "__self__", None)
    return getattr(handler, "__name__", "") == "bypass" and type(owner).__module__.startswith("submitit.")


def sigterm_as_interrupt() -> None:
    """In the main thread: SIGTERM raises KeyboardInterrupt (unless someone else handles SIGTERM).

    submitit's job wrapper ignores SIGTERM (it expects SIGUSR2 before a preemption and requeues
    checkpointable jobs); a tbexp job has no checkpoint, and ``scancel`` or the end of its time
    limit sends SIGTERM and then, ``KillWait`` seconds later, SIGKILL. So submitit's handler is
    replaced too: the job closes its MLflow runs KILLED in that grace time (its completed tests
    stay cached) instead of being killed with its case run left RUNNING.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    current = signal.getsignal(signal.SIGTERM)
    if current in (signal.SIG_DFL, None, _raise_interrupt) or _submitit_bypass(current):
        signal.signal(signal.SIGTERM, _raise_interrupt)
