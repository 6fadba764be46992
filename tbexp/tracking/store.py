"""The stores of a study, checked before anything uses them (``tbexp store``: :mod:`tbexp.cli.commands.store`).

A study writes two stores under ``runs_dir``: the result cache (``cache/``, the truth:
every completed test) and the MLflow store (``mlflow.db`` + ``mlartifacts/``, a view of
it). :func:`preflight` runs before any MLflow client is built and before any test:

- ``runs_dir`` and the cache must be writable (a read-only filesystem fails at once,
  naming the folder, instead of retrying inside SQLAlchemy);
- an existing ``mlflow.db`` must be an SQLite file holding an MLflow schema: a 0-byte,
  foreign or damaged file is refused, naming it, saying that the result cache is intact
  and how to recover (move it aside; ``tbexp store rebuild`` relogs every cached job).

Sweep state (the sweep run a multirun's jobs log under) lives under ``runs_dir/sweeps``,
keyed by the tracking store and the Hydra sweep folder, so sweeps that share a Hydra folder
never cross-link their stores.

Examples
--------
>>> from tbexp.tracking.store import sqlite_path
>>> str(sqlite_path("sqlite:////data/runs/mlflow.db"))
'/data/runs/mlflow.db'
>>> sqlite_path("http://127.0.0.1:5000") is None
True
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import StoreError

__all__ = ["preflight", "check_writable_dir", "check_sqlite_store", "sqlite_path", "sweep_state_file",
           "write_sweep_state", "read_sweep_state", "read_sweep_info", "SWEEP_ENV"]

_SQLITE_MAGIC = b"SQLite format 3\x00"
_MLFLOW_TABLES = {"experiments", "runs", "alembic_version"}
SWEEP_ENV = "TBEXP_SWEEP_RUN"  # {"uri", "run_id"} of the current multirun, inherited by its jobs


def sqlite_path(uri: str) -> Path | None:
    """The file of a ``sqlite:///`` URI, ``None`` for any other store.

    Parameters
    ----------
    uri : str
        The tracking store.
    """
    return Path(uri[len("sqlite:///"):]) if uri.startswith("sqlite:///") else None


def check_writable_dir(path: str | Path, what: str) -> None:
    """Create ``path`` if needed and write a probe file in it; :class:`StoreError` naming it if not.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    what : str
        What the message calls it (``runs_dir``, ``the result cache``).
    """
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / f".write-probe-{os.getpid()}"
        with open(probe, "wb") as fh:
            fh.write(b"ok")
            fh.flush()
            os.fsync(fh.fileno())
        probe.unlink()
    except OSError as exc:
        raise StoreError(f"{what} {p} is not writable: {exc.strerror or exc}; nothing was run "
                         "(choose another runs_dir=…)") from None


def _recover_hint(db: Path, cache: Path | None) -> str:
    kept = f"the result cache {cache} is intact; " if cache is not None else ""
    return (f"{kept}move the file aside (mv {db} {db}.bad) and rerun the same command to log into a new store, "
            f"or run `tbexp store rebuild --runs-dir {db.parent}` to relog every cached job into a fresh store")


def check_sqlite_store(db: str | Path, cache: str | Path | None = None) -> None:
    """Refuse a 0-byte, foreign or damaged MLflow SQLite file (a missing file is a new store).

    Parameters
    ----------
    db : str or pathlib.Path
        The ``mlflow.db`` file.
    cache : str or pathlib.Path, optional
        The result cache, named in the message as intact.

    Raises
    ------
    StoreError
        Naming the file, saying the result cache is intact and how to recover.
    """
    db = Path(db)
    cache = Path(cache) if cache is not None else None
    if not db.exists():
        return
    if not db.is_file():
        raise StoreError(f"MLflow store {db} is not a file; {_recover_hint(db, cache)}")
    size = db.stat().st_size
    if size == 0:
        raise StoreError(f"MLflow store {db} is an empty (0-byte) file, not a store (was it truncated? its history "
                         f"would be lost silently); {_recover_hint(db, cache)}")
    with open(db, "rb") as fh:
        head = fh.read(len(_SQLITE_MAGIC))
    if head != _SQLITE_MAGIC:
        raise StoreError(f"MLflow store {db} is not an SQLite file ({size} bytes); {_recover_hint(db, cache)}")
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            tables = {r[0] for r in con.execute("select name from sqlite_master where type='table'")}
            check = con.execute("pragma quick_check").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError as exc:
        if "locked" in str(exc) or "busy" in str(exc):
            return  # a live writer holds it: a working store
        raise StoreError(f"MLflow store {db} is damaged ({exc}); {_recover_hint(db, cache)}") from None
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"MLflow store {db} is damaged ({exc}); {_recover_hint(db, cache)}") from None
    if check != "ok":
        raise StoreError(f"MLflow store {db} is damaged (integrity check: {check}); {_recover_hint(db, cache)}")
    missing = _MLFLOW_TABLES - tables
    if missing:
        raise StoreError(f"MLflow store {db} is an SQLite file of something else (no MLflow tables "
                         f"{sorted(missing)}); {_recover_hint(db, cache)}")


def preflight(runs_dir: str | Path, tracking_cfg: Mapping[str, Any] | None) -> None:
    """Check every store of a job before any test and before any MLflow client is built.

    Parameters
    ----------
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder.
    tracking_cfg : mapping of str to Any, optional
        The ``tracking`` config section.

    Raises
    ------
    StoreError
        When ``runs_dir`` or the cache is not writable, or ``mlflow.db`` is not an MLflow store.
    """
    from .mlflow_tracker import resolve_tracking_uri

    runs = Path(runs_dir)
    check_writable_dir(runs, "runs_dir")
    check_writable_dir(runs / "cache" / "tests", "the result store")
    if not (tracking_cfg or {}).get("enabled", True):
        return
    from ._mlflow import check_uri_scheme

    uri = resolve_tracking_uri(tracking_cfg, runs)
    check_uri_scheme(uri)  # a URI MLflow cannot use: refused before any test
    db = sqlite_path(uri)
    if db is not None:
        check_writable_dir(db.parent, "the folder of the MLflow store")
        check_sqlite_store(db, runs / "cache")


# --- sweep state -------------------------------------------------------------------------------
def _h(s: str) -> str:
    return hashlib.sha256(s.encode()).hexdigest()[:16]


def sweep_state_file(runs_dir: str | Path, uri: str, sweep_dir: str | Path) -> Path:
    """``<runs_dir>/sweeps/<store hash>/<sweep folder hash>.json``: one file per store and sweep.

    Parameters
    ----------
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder.
    uri : str
        The tracking store.
    sweep_dir : str or pathlib.Path
        The Hydra sweep folder.
    """
    return Path(runs_dir) / "sweeps" / _h(uri) / f"{_h(str(Path(sweep_dir).resolve()))}.json"


def write_sweep_state(runs_dir: str | Path, uri: str, sweep_dir: str | Path, run_id: str,
                      extra: dict | None = None) -> Path:
    """Record the sweep run (and ``extra``, e.g. the swept keys) for the jobs: a file under ``runs_dir`` and the environment.

    Parameters
    ----------
    runs_dir, uri, sweep_dir : str or pathlib.Path, str, str or pathlib.Path
        As in :func:`sweep_state_file`.
    run_id : str
        The sweep run.
    extra : dict, optional
        More to record (``{"swept": [...]}``).

    Returns
    -------
    pathlib.Path
        The state file.
    """
    f = sweep_state_file(runs_dir, uri, sweep_dir)
    f.parent.mkdir(parents=True, exist_ok=True)
    state = {**(extra or {}), "run_id": run_id, "uri": uri, "sweep_dir": str(Path(sweep_dir).resolve()),
             "pid": os.getpid()}
    tmp = f.with_suffix(f".tmp-{os.getpid()}")
    tmp.write_text(json.dumps(state))
    os.replace(tmp, f)
    os.environ[SWEEP_ENV] = json.dumps({**(extra or {}), "uri": uri, "run_id": run_id})
    return f


def read_sweep_info(runs_dir: str | Path, uri: str, sweep_dir: str | Path) -> dict:
    """What the multirun callback recorded for a job logging to ``uri`` (``run_id``, ``swept``…); ``{}`` if none.

    Never the state of another store.

    Parameters
    ----------
    runs_dir, uri, sweep_dir : str or pathlib.Path, str, str or pathlib.Path
        As in :func:`sweep_state_file` (``uri``: the job's store).
    """
    env = os.environ.get(SWEEP_ENV)
    if env:
        try:
            st = json.loads(env)
            if st.get("uri") == uri:
                return st
        except ValueError:
            pass
    f = sweep_state_file(runs_dir, uri, sweep_dir)
    if f.is_file():
        st = json.loads(f.read_text())
        if st.get("uri") == uri:
            return st
    return {}


def read_sweep_state(runs_dir: str | Path, uri: str, sweep_dir: str | Path) -> str | None:
    """The sweep run id for a job logging to ``uri``, or ``None``; never one of another store.

    Parameters
    ----------
    runs_dir, uri, sweep_dir : str or pathlib.Path, str, str or pathlib.Path
        As in :func:`read_sweep_info`.
    """
    return read_sweep_info(runs_dir, uri, sweep_dir).get("run_id")
