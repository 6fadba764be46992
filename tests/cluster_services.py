"""Real cluster services for the cluster tier (``tests/test_cluster*.py``), all on 127.0.0.1.

- :func:`slurm_cluster`: the one-node SLURM cluster of ``tools/slurm-local.sh`` (Debian's
  slurm-wlm, munge, slurmdbd on MariaDB), started in a directory, stopped by PID.
- :func:`postgres_server`: a PostgreSQL cluster of its own (Debian's ``postgresql``): ``initdb``
  in a temporary directory, ``pg_ctl start`` on a free port, as the ``postgres`` user (PostgreSQL
  refuses to run as root); yields the URI of a fresh database.
- :func:`mlflow_server_on`: ``mlflow server --backend-store-uri postgresql://…
  --artifacts-destination DIR`` in its own process group, polled with a generous budget.
- :func:`cluster_unavailable`: why the tier cannot run here (not root, no apt-get, …), or None.

Every helper tears down what it started in a ``finally`` (by PID or process group), on
success, failure and timeout alike.
"""

from __future__ import annotations

import os
import pwd
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from conftest import READY_BUDGET, free_port, kill_group, wait_healthy

ROOT = Path(__file__).resolve().parent.parent
SLURM_LOCAL = ROOT / "tools" / "slurm-local.sh"
PG_BIN = Path("/usr/lib/postgresql")
SLURM_BINARIES = ("slurmctld", "slurmd", "sbatch", "munged", "slurmdbd", "mariadbd")


def _pg_bindir() -> Path | None:
    found = sorted(PG_BIN.glob("*/bin/initdb"))
    return found[-1].parent if found else None


def cluster_unavailable() -> str | None:
    """Why the cluster tier cannot run on this machine (None: it can)."""
    if os.geteuid() != 0:
        return "the cluster tier starts slurmd/slurmctld and a PostgreSQL cluster: it must run as root"
    if not all(shutil.which(b) for b in SLURM_BINARIES) or _pg_bindir() is None:
        if not shutil.which("apt-get"):
            return "slurm-wlm/slurmdbd/munge/mariadb-server/postgresql are not installed and there is no apt-get"
        out = subprocess.run([str(SLURM_LOCAL), "install"], capture_output=True, text=True)
        if out.returncode != 0:
            return f"could not install the Debian packages: {out.stderr.strip()[-300:]}"
        if _pg_bindir() is None:
            env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
            out = subprocess.run(["apt-get", "install", "-y", "-qq", "postgresql"], capture_output=True, text=True,
                                 env=env)
            if out.returncode != 0 or _pg_bindir() is None:
                return f"could not install postgresql: {out.stderr.strip()[-300:]}"
    try:
        pwd.getpwnam("postgres")
    except KeyError:
        return "no 'postgres' user to run PostgreSQL as (it refuses to run as root)"
    try:
        import psycopg2  # noqa: F401  (MLflow's PostgreSQL driver)
    except ImportError:
        return "psycopg2 is not installed (pip install psycopg2-binary)"
    return None


@contextmanager
def slurm_cluster(d: Path):
    """The one-node SLURM cluster in ``d``; yields the environment to use it (``SLURM_CONF``)."""
    try:
        out = subprocess.run([str(SLURM_LOCAL), "start", str(d)], capture_output=True, text=True,
                             timeout=READY_BUDGET)
        if out.returncode != 0:
            raise RuntimeError(f"tools/slurm-local.sh start failed: {out.stderr.strip()[-2000:]}")
        yield {"SLURM_CONF": str(d / "slurm.conf")}
    finally:
        subprocess.run([str(SLURM_LOCAL), "stop", str(d)], capture_output=True, text=True, timeout=READY_BUDGET)


def slurm_daemons_alive(d: Path) -> list[str]:
    """The daemons of the cluster in ``d`` that still run (by their PID files)."""
    alive = []
    for name in ("slurmd", "slurmctld", "slurmdbd", "mariadbd", "munged"):
        f = d / f"{name}.pid"
        try:
            os.kill(int(f.read_text().strip()), 0)
        except (OSError, ValueError):
            continue
        alive.append(name)
    return alive


def _as_postgres(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    pw = pwd.getpwnam("postgres")

    def demote() -> None:  # pragma: no cover - runs in the child
        os.setgid(pw.pw_gid)
        os.setuid(pw.pw_uid)

    return subprocess.run(cmd, preexec_fn=demote, capture_output=True, text=True, cwd="/tmp",
                          env={"PATH": os.environ.get("PATH", ""), "LC_ALL": "C.UTF-8", "HOME": "/tmp"}, **kw)


@contextmanager
def postgres_server(database: str = "mlflow"):
    """A PostgreSQL cluster on 127.0.0.1:<free port> (its own data directory, trust auth on
    127.0.0.1 only); yields ``(uri, data_dir)`` of database ``database`` (owner ``tbexp``)."""
    bindir = _pg_bindir()
    assert bindir is not None, "postgresql is not installed"
    # /tmp, not pytest's tmp_path: the postgres user must reach its data directory
    top = Path(tempfile.mkdtemp(prefix="tbexp-pg-"))
    pw = pwd.getpwnam("postgres")
    os.chown(top, pw.pw_uid, pw.pw_gid)
    data, port = top / "data", free_port()
    started = False
    try:
        out = _as_postgres([str(bindir / "initdb"), "-D", str(data), "-U", "tbexp", "--auth=trust", "-E", "UTF8",
                            "--no-sync"], timeout=READY_BUDGET)
        assert out.returncode == 0, out.stderr[-2000:]
        opts = f"-p {port} -k {top} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=200"
        out = _as_postgres([str(bindir / "pg_ctl"), "-D", str(data), "-l", str(top / "postgres.log"), "-o", opts,
                            "-w", "-t", str(int(READY_BUDGET)), "start"], timeout=READY_BUDGET + 30)
        started = out.returncode == 0
        assert started, out.stderr[-2000:] + (top / "postgres.log").read_text()[-2000:]
        out = _as_postgres([str(bindir / "createdb"), "-h", "127.0.0.1", "-p", str(port), "-U", "tbexp", database],
                           timeout=READY_BUDGET)
        assert out.returncode == 0, out.stderr[-2000:]
        # the psycopg2 driver named: SQLAlchemy 2.1 reads a bare postgresql:// as psycopg (3)
        yield f"postgresql+psycopg2://tbexp@127.0.0.1:{port}/{database}", data
    finally:
        if data.exists() and (data / "postmaster.pid").exists():
            _as_postgres([str(bindir / "pg_ctl"), "-D", str(data), "-m", "fast", "-w", "-t", "120", "stop"],
                         timeout=300)
        shutil.rmtree(top, ignore_errors=True)


def create_database(uri: str, name: str) -> str:
    """A new database ``name`` on the server of ``uri``; its URI."""
    import psycopg2

    con = psycopg2.connect(uri.replace("+psycopg2", ""))
    con.autocommit = True
    with con.cursor() as cur:
        cur.execute(f'CREATE DATABASE "{name}"')
    con.close()
    return uri.rsplit("/", 1)[0] + "/" + name


def postgres_pid(data: Path) -> int | None:
    """The postmaster's PID (first line of ``postmaster.pid``), or None when it is not running."""
    try:
        return int((data / "postmaster.pid").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


@contextmanager
def mlflow_server_on(backend_uri: str, d: Path, budget: float = READY_BUDGET):
    """``mlflow server`` on 127.0.0.1:<free port> with ``backend_uri`` as its store and
    ``d/artifacts`` as its artifact destination; yields ``(url, proc)``, kills its group at exit."""
    d.mkdir(parents=True, exist_ok=True)
    port = free_port()
    with open(d / "server.log", "ab") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
             "--backend-store-uri", backend_uri, "--artifacts-destination", str(d / "artifacts"), "--workers", "2"],
            cwd=d, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        url = f"http://127.0.0.1:{port}"
        wait_healthy(url, proc, budget, d / "server.log")
        yield url, proc
    finally:
        kill_group(proc)


def wait_for(cond, budget: float = READY_BUDGET, poll: float = 0.5, what: str = "condition"):
    """Poll ``cond()`` until it returns something true (returned); a generous budget."""
    end = time.monotonic() + budget
    while True:
        v = cond()
        if v:
            return v
        if time.monotonic() > end:
            raise TimeoutError(f"{what} not reached within {budget:g} s")
        time.sleep(poll)
