"""The stores of a study, checked before anything uses them; ``tbexp store check|rebuild``.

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

import argparse
import hashlib
import json
import os
import sqlite3
import time
from pathlib import Path
from typing import Any, Mapping

from ..errors import StoreError

__all__ = ["preflight", "check_writable_dir", "check_sqlite_store", "sqlite_path", "sweep_state_file",
           "write_sweep_state", "read_sweep_state", "main", "SWEEP_ENV"]

_SQLITE_MAGIC = b"SQLite format 3\x00"
_MLFLOW_TABLES = {"experiments", "runs", "alembic_version"}
SWEEP_ENV = "TBEXP_SWEEP_RUN"  # {"uri", "run_id"} of the current multirun, inherited by its jobs


def sqlite_path(uri: str) -> Path | None:
    """The file of a ``sqlite:///`` URI, ``None`` for any other store."""
    return Path(uri[len("sqlite:///"):]) if uri.startswith("sqlite:///") else None


def check_writable_dir(path: str | Path, what: str) -> None:
    """Create ``path`` if needed and write a probe file in it; :class:`StoreError` naming it if not."""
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
    """Check every store of a job before any test and before any MLflow client is built."""
    from .mlflow_tracker import resolve_tracking_uri

    runs = Path(runs_dir)
    check_writable_dir(runs, "runs_dir")
    check_writable_dir(runs / "cache" / "tests", "the result store")
    if not (tracking_cfg or {}).get("enabled", True):
        return
    db = sqlite_path(resolve_tracking_uri(tracking_cfg, runs))
    if db is not None:
        check_writable_dir(db.parent, "the folder of the MLflow store")
        check_sqlite_store(db, runs / "cache")


# --- sweep state -------------------------------------------------------------------------------
def _h(s: str) -> str:
    return hashlib.sha256(s.encode()).hexdigest()[:16]


def sweep_state_file(runs_dir: str | Path, uri: str, sweep_dir: str | Path) -> Path:
    """``<runs_dir>/sweeps/<store hash>/<sweep folder hash>.json``: one file per store and sweep."""
    return Path(runs_dir) / "sweeps" / _h(uri) / f"{_h(str(Path(sweep_dir).resolve()))}.json"


def write_sweep_state(runs_dir: str | Path, uri: str, sweep_dir: str | Path, run_id: str) -> Path:
    """Record the sweep run for the jobs (a file under ``runs_dir`` and the environment)."""
    f = sweep_state_file(runs_dir, uri, sweep_dir)
    f.parent.mkdir(parents=True, exist_ok=True)
    state = {"run_id": run_id, "uri": uri, "sweep_dir": str(Path(sweep_dir).resolve()), "pid": os.getpid()}
    tmp = f.with_suffix(f".tmp-{os.getpid()}")
    tmp.write_text(json.dumps(state))
    os.replace(tmp, f)
    os.environ[SWEEP_ENV] = json.dumps({"uri": uri, "run_id": run_id})
    return f


def read_sweep_state(runs_dir: str | Path, uri: str, sweep_dir: str | Path) -> str | None:
    """The sweep run id for a job logging to ``uri``, or ``None``; never one of another store."""
    env = os.environ.get(SWEEP_ENV)
    if env:
        try:
            st = json.loads(env)
            if st.get("uri") == uri:
                return st.get("run_id")
        except ValueError:
            pass
    f = sweep_state_file(runs_dir, uri, sweep_dir)
    if f.is_file():
        st = json.loads(f.read_text())
        if st.get("uri") == uri:
            return st.get("run_id")
    return None


# --- tbexp store check | rebuild ------------------------------------------------------------------
def _check(runs: Path, uri: str | None) -> int:
    from ..experiment.results import ResultStore
    from .mlflow_tracker import default_tracking_uri

    uri = uri or default_tracking_uri(runs)
    status = 0
    db = sqlite_path(uri)
    if db is not None:
        try:
            check_sqlite_store(db, runs / "cache")
            print(f"MLflow store {db}: " + ("ok" if db.exists() else "absent (a new store will be created)"))
        except StoreError as exc:
            print(str(exc))
            status = 2
    else:
        print(f"MLflow store {uri}: not a local SQLite file; not checked")
    store = ResultStore(runs / "cache" / "tests")
    keys = store.keys()
    bad = [(k, why) for k in keys if (why := store.verify(k)) is not None]
    print(f"result cache {store.root}: {len(keys)} tests, {len(bad)} damaged"
          + (" (they are recomputed by the next run)" if bad else ""))
    for k, why in bad[:10]:
        print(f"  damaged {store.root / k[:2] / k}: {why}")
    print(f"jobs recorded for `tbexp store rebuild`: {len(store.jobs())} ({store.jobs_dir})")
    return status


def _rebuild(runs: Path, uri: str | None, experiment: str | None) -> int:
    from ..experiment.job import case_figures
    from ..experiment.results import ResultStore, aggregate
    from ..experiment.runner import StudyOutcome, prepare
    from .mlflow_tracker import Tracker, default_tracking_uri

    uri = uri or default_tracking_uri(runs)
    db = sqlite_path(uri)
    if db is not None and db.exists():
        aside = db.with_name(f"{db.name}.{time.strftime('%Y%m%dT%H%M%S')}.bak")
        os.replace(db, aside)
        print(f"moved the old store aside: {aside}")
    store = ResultStore(runs / "cache" / "tests")
    jobs = store.jobs()
    if not jobs:
        print(f"no jobs recorded in {store.jobs_dir}: nothing to relog")
        return 2
    done = skipped = 0
    trackers: dict[str, Tracker] = {}
    for job_key, man in sorted(jobs.items(), key=lambda kv: kv[1].get("written", 0)):
        cfg = dict(man["cfg"])
        cfg["runs_dir"] = str(runs)
        study = prepare(cfg, preflight=False)
        results = [store.get(k) for k in man["tests"]]
        curve = [store.get(k) for k in man.get("curve", [])]
        missing = sum(r is None for r in results + curve)
        if missing:
            print(f"job {study.case} ({job_key[:12]}): {missing} of its tests are not (or no longer) in the cache: "
                  "skipped; rerun its command to recompute them")
            skipped += 1
            continue
        exp = experiment or cfg.get("tracking", {}).get("experiment", "tbexp")
        tracker = trackers.get(exp) or trackers.setdefault(exp, Tracker(uri, exp, runs))
        outcome = StudyOutcome(study=study, results=results, rows=aggregate(results), curve=curve,
                               cached=len(results))
        figs = case_figures(outcome) if cfg.get("figures", {}).get("enabled", True) else {}
        run_id = tracker.log_job(outcome, config_yaml=man.get("config_yaml", json.dumps(cfg, indent=1)),
                                 figures=figs, log_tests=bool(cfg.get("tracking", {}).get("log_tests", True)),
                                 extra_tags={"tbexp.rebuilt": "true",
                                             "tbexp.overrides": json.dumps(man.get("overrides", []))})
        print(f"job {study.case} ({job_key[:12]}): {len(results)} tests relogged as run {run_id} in {uri}")
        done += 1
    print(f"{done} job(s) relogged, {skipped} skipped")
    return 0 if not skipped else 3


def main(argv: list[str] | None = None) -> int:
    """``tbexp store check|rebuild [--runs-dir DIR] [--uri URI]``."""
    p = argparse.ArgumentParser(prog="tbexp store", description="check the stores of a study, or rebuild its "
                                "MLflow store from the result cache")
    sub = p.add_subparsers(dest="cmd", required=True)
    for name, text in (("check", "check the MLflow store and every cached result"),
                       ("rebuild", "move the MLflow store aside and relog every cached job into a fresh one")):
        sp = sub.add_parser(name, help=text, description=text)
        sp.add_argument("--runs-dir", default="runs", help="the study's runs folder (default: ./runs)")
        sp.add_argument("--uri", default=None, help="tracking URI (default: sqlite:///<runs-dir>/mlflow.db)")
        if name == "rebuild":
            sp.add_argument("--experiment", default=None, help="log every job to this experiment "
                            "(default: each job's tracking.experiment)")
    a = p.parse_args(argv)
    runs = Path(a.runs_dir).expanduser().resolve()
    if a.cmd == "check":
        return _check(runs, a.uri)
    return _rebuild(runs, a.uri, a.experiment)
