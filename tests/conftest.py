"""Shared test fixtures.

Real services on a busy machine: :func:`start_mlflow_server` starts ``mlflow server`` in its
own process group (``start_new_session=True``), polls its ``/health`` with a generous budget
(600 s: a loaded 2-core machine starts it in minutes, not seconds) and kills the whole group
(uvicorn, the job runner, the huey consumers) in a ``finally``, on success, failure and
timeout alike. Tests assert behaviour, never wall-clock limits.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager, suppress
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

READY_BUDGET = 600.0  # s: readiness of a service on a loaded machine


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def group_members(pgid: int) -> list[int]:
    """PIDs of the live (not zombie) processes in process group ``pgid`` (from /proc)."""
    return [int(d.name) for d in Path("/proc").iterdir()
            if d.name.isdigit() and (st := _stat(int(d.name))) is not None and st[0] != "Z" and int(st[2]) == pgid]


def _stat(pid: int) -> list[str] | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat[stat.rindex(")") + 2:].split()


def default_sigint() -> None:
    """``preexec_fn`` for a child that is sent SIGINT: Ctrl-C's default disposition.

    A shell starts background jobs (``make test &``, a CI runner's ``cmd &``) with SIGINT
    ignored, and a child inherits that; Python then leaves it ignored, as Unix programs do,
    so a test that sends SIGINT must give its child the default back.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie is dead)."""
    st = _stat(pid)
    return st is not None and st[0] != "Z"


def descendants(pid: int) -> list[int]:
    """Live descendants of ``pid`` (children, grandchildren…), from /proc."""
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and (st := _stat(int(d.name))) is not None and st[0] != "Z":
            kids.setdefault(int(st[1]), []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.append(k)
            todo.append(k)
    return out


def wait_until(cond, budget: float = READY_BUDGET, poll: float = 0.05) -> None:
    """Poll ``cond()`` until true; a generous budget (a loaded machine is slow, never a failure)."""
    end = time.monotonic() + budget
    while not cond():
        if time.monotonic() > end:
            raise TimeoutError(f"condition not reached within {budget:g} s")
        time.sleep(poll)


def kill_group(proc: subprocess.Popen, grace: float = 20.0) -> None:
    """SIGTERM the process group of ``proc``, SIGKILL what is left, reap, wait until it is empty."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, READY_BUDGET)):
        with suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        end = time.monotonic() + wait
        while time.monotonic() < end:
            with suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=0.2)
            if proc.poll() is not None and not group_members(proc.pid):
                return


def wait_healthy(url: str, proc: subprocess.Popen, budget: float = READY_BUDGET, log: Path | None = None) -> None:
    """Poll ``url/health`` until it answers 200; raise if the process exits or the budget runs out."""
    end = time.monotonic() + budget
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError("mlflow server exited: " + (log.read_text()[-2000:] if log else ""))
        try:
            with urllib.request.urlopen(url + "/health", timeout=5) as r:
                if r.status == 200:
                    return
        except OSError:
            time.sleep(0.5)
    raise TimeoutError(f"mlflow server {url} did not answer within {budget:g} s")


def spawn_mlflow_server(d: Path, port: int) -> subprocess.Popen:
    """``mlflow server`` on 127.0.0.1:port with a SQLite store in ``d``, in its own process group."""
    d.mkdir(parents=True, exist_ok=True)
    with open(d / "server.log", "ab") as log:
        return subprocess.Popen(
            [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
             "--backend-store-uri", f"sqlite:///{d / 'server.db'}", "--artifacts-destination", str(d / "artifacts"),
             "--workers", "1"],
            cwd=d, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


@contextmanager
def start_mlflow_server(d: Path, port: int | None = None, budget: float = READY_BUDGET):
    """A live ``mlflow server`` (yields ``(url, proc)``); its whole process group is killed at exit."""
    port = port or free_port()
    proc = spawn_mlflow_server(d, port)
    try:
        url = f"http://127.0.0.1:{port}"
        wait_healthy(url, proc, budget, d / "server.log")
        yield url, proc
    finally:
        kill_group(proc)


def reference_solve(
    torque,
    lam,
    mu,
    theta0,
    *,
    barrier=None,
    r=0.6,
    side=-1,
    duration=120.0,
    rate=240.0,
    omega_init=0.0,
    rtol=1e-12,
    atol=1e-14,
):
    """An independent reference for eq. (5) with a one-sided barrier (no tbexp code used).

    scipy DOP853, segment by segment with sgn(θ') fixed, restarted at every velocity zero and
    barrier hit located by solve_ivp's own event finder. ``torque(θ)`` is the conservative
    torque −V'(θ) (scalar). Returns ``(t, theta, omega, events)`` with events as
    ``(kind, time, theta, omega_before, omega_after)``. Rest: a velocity zero where
    |torque| ≤ μ, or on the barrier with the torque pushing into it.
    """
    ts = np.arange(int(math.floor(duration * rate + 1e-9)) + 1) / rate
    theta = np.full(ts.size, np.nan)
    omega = np.full(ts.size, np.nan)
    t, th, v = 0.0, float(theta0), float(omega_init)
    events = []
    k = 0
    while t < ts[-1]:
        if v == 0.0:
            tq = torque(th)
            if abs(tq) <= mu or (barrier is not None and th == barrier and tq * side > 0):
                theta[k:], omega[k:] = th, 0.0
                events.append(("stick", t, th, 0.0, 0.0))
                k = ts.size
                break
            s = math.copysign(1.0, tq)
        else:
            s = math.copysign(1.0, v)

        def rhs(_t, y, s=s):
            return [y[1], -lam * y[1] + torque(y[0]) - mu * s]

        def vzero(_t, y):
            return y[1]

        vzero.terminal, vzero.direction = True, -s
        evs = [vzero]
        if barrier is not None and s == side:

            def hit(_t, y):
                return y[0] - barrier

            hit.terminal, hit.direction = True, side
            evs.append(hit)
        sol = solve_ivp(rhs, (t, ts[-1]), [th, v], method="DOP853", rtol=rtol, atol=atol,
                        dense_output=True, events=evs)
        assert sol.status >= 0, sol.message
        cands = [(te[0], i) for i, te in enumerate(sol.t_events) if te.size]
        t_end, which = min(cands) if cands else (sol.t[-1], None)
        k1 = int(np.searchsorted(ts, t_end, side="left")) if which is not None else ts.size
        if k1 > k:
            y = sol.sol(ts[k:k1])
            theta[k:k1], omega[k:k1] = y[0], y[1]
            k = k1
        if which is None:
            break
        y_end = sol.sol(t_end)
        t = float(t_end)
        if which == 0:
            th, v = float(y_end[0]), 0.0
            events.append(("velocity_zero", t, th, 0.0, 0.0))
        else:
            th, vm = barrier, float(y_end[1])
            v = -r * vm
            events.append(("impact", t, th, vm, v))
    if k < ts.size:
        theta[k:], omega[k:] = th, v
    return ts, theta, omega, events


@pytest.fixture
def reference():
    """The independent scipy reference integrator :func:`reference_solve`."""
    return reference_solve


_CORE = ("numpy", "scipy", "pandas", "hydra-core", "omegaconf", "mlflow", "opencv-python-headless", "PyWavelets",
         "matplotlib", "numba", "magpylib", "optuna", "pytest", "pytest-xdist", "ruff", "mypy")


def pytest_sessionstart(session):
    """Print the versions this run tests, even under ``-q`` (pytest's own header is quiet there)."""
    if hasattr(session.config, "workerinput"):  # an xdist worker: the controller prints them
        return
    tr = session.config.pluginmanager.get_plugin("terminalreporter")
    if tr is not None:
        for line in _versions():
            tr.write_line(line)


def _versions() -> list[str]:
    """The versions this run tests, and whether they are the lock's (requirements/lock.txt)."""
    from importlib.metadata import PackageNotFoundError, distributions, version

    def ver(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "absent"

    lines = ["packages: " + ", ".join(f"{n} {ver(n)}" for n in _CORE)]
    lock = Path(__file__).resolve().parents[1] / "requirements" / "lock.txt"
    if lock.is_file():
        pinned = dict(line.split("==", 1) for line in lock.read_text().splitlines()
                      if line and not line.startswith("#") and "==" in line)
        have = {d.metadata["Name"].lower().replace("_", "-"): d.version for d in distributions()}
        off = [f"{n} {have.get(n.lower().replace('_', '-'), 'absent')} (lock {v})" for n, v in pinned.items()
               if have.get(n.lower().replace("_", "-")) != v]
        lines.append(f"environment: {'the lock exactly' if not off else 'differs from the lock: ' + ', '.join(off)}"
                     f" ({len(pinned)} pinned in {lock.relative_to(lock.parents[1])})")
    return lines


def pytest_sessionfinish(session, exitstatus):
    """The suite leaves no child process behind: any left is listed, killed, and fails the run."""
    left = descendants(os.getpid())
    if not left:
        return
    lines = []
    for pid in left:
        try:
            lines.append(f"{pid}: {Path(f'/proc/{pid}/cmdline').read_bytes().replace(bytes(1), b' ').decode()[:200]}")
        except OSError:
            continue
    for pid in left:
        with suppress(OSError):
            os.kill(pid, signal.SIGKILL)
    if lines:
        sys.stderr.write("\nthe test suite left child processes behind (killed now):\n  " + "\n  ".join(lines) + "\n")
        session.exitstatus = 1


def pytest_collection_modifyitems(config, items):
    """The longest tests of a tier first: those also marked ``slow`` (stable order otherwise).

    In the integration tier they are the UI's browser check and the server dying under four
    joblib workers (minutes each on a loaded machine); started last, one of them would be the
    tier's tail with the other workers idle. The default and slow tiers have none or only
    those, so their order is unchanged.
    """
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@contextmanager
def code_tree_lock(tmp_path_factory, exclusive: bool):
    """Hold the lock on the shared code tree (the checkout's tbexp and .venv) across xdist workers.

    The rerun memo's key covers tbexp's code, the installed distributions and their entry
    points, and a sweep writes no memo when they changed while it ran. Tests that change them
    (a touched module, a plugin installed into .venv) take it exclusively; the tests whose
    sweeps must write a memo take it shared. The lock file sits in the session's temporary
    root, which every worker of one session shares.
    """
    import fcntl

    path = tmp_path_factory.getbasetemp().parent / "tbexp-code-tree.lock"
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
