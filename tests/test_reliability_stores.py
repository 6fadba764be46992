"""Stores checked before use: damaged/empty/foreign mlflow.db, read-only runs_dir, checksummed cache."""

import json
import os
import sqlite3
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from helpers import SMALL, compose_cfg, run_tbexp
from mlflow.tracking import MlflowClient

from tbexp.errors import StoreError
from tbexp.experiment.cache.results import ResultStore
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import prepare
from tbexp.tracking.store import check_sqlite_store

FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false"]
JOB = ["case=case2", "case.angles_deg=[3.3,8.6]", "repeats=2", "source.duration=40", "figures.curve_points=2",
       "progress=false", "tracking.experiment=store-test"]


def _env():
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    return env


def _tbexp(args, cwd, check=True):
    return run_tbexp(*args, cwd=cwd, check=check)


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """A real study: one job logged to a SQLite store (runs_dir) in a separate process."""
    d = tmp_path_factory.mktemp("logged")
    _tbexp([*JOB, f"runs_dir={d / 'runs'}", f"hydra.run.dir={d / 'h'}"], d)
    return d / "runs"


def _copy_runs(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst, symlinks=True)
    return dst


def _refusal(runs: Path) -> str:
    with pytest.raises(StoreError) as err:
        prepare(compose_cfg(JOB, runs_dir=runs))
    return str(err.value)


def test_a_truncated_mlflow_db_is_refused_naming_it_and_the_intact_cache(logged, tmp_path):
    runs = _copy_runs(logged, tmp_path / "runs")
    db = runs / "mlflow.db"
    os.truncate(db, db.stat().st_size // 3)
    msg = _refusal(runs)
    assert f"MLflow store {db} is damaged" in msg
    assert f"the result cache {runs / 'cache'} is intact" in msg
    assert f"mv {db} {db}.bad" in msg and "tbexp store rebuild" in msg


def test_an_empty_mlflow_db_is_refused_not_taken_as_a_new_store(logged, tmp_path):
    runs = _copy_runs(logged, tmp_path / "runs")
    (runs / "mlflow.db").write_bytes(b"")
    msg = _refusal(runs)
    assert "0-byte" in msg and str(runs / "mlflow.db") in msg and "intact" in msg
    assert (runs / "mlflow.db").stat().st_size == 0  # left as it was


def test_a_foreign_file_or_database_is_refused(tmp_path):
    db = tmp_path / "mlflow.db"
    db.write_text("not a database at all\n")
    with pytest.raises(StoreError, match="is not an SQLite file"):
        check_sqlite_store(db, tmp_path / "cache")
    db.unlink()
    con = sqlite3.connect(db)
    con.execute("create table invoices (id integer)")
    con.commit()
    con.close()
    with pytest.raises(StoreError, match=r"SQLite file of something else .*'alembic_version', 'experiments', 'runs'"):
        check_sqlite_store(db, tmp_path / "cache")


def test_a_sound_store_passes_the_check(logged):
    check_sqlite_store(logged / "mlflow.db", logged / "cache")


def test_store_check_and_rebuild_relog_every_cached_test_into_a_fresh_store(logged, tmp_path):
    runs = _copy_runs(logged, tmp_path / "runs")
    db = runs / "mlflow.db"
    os.truncate(db, db.stat().st_size // 3)
    check = run_tbexp("store", "check", "--runs-dir", str(runs), cwd=tmp_path)
    assert check.returncode == 2 and "is damaged" in check.stdout and "0 damaged" in check.stdout
    rebuild = run_tbexp("store", "rebuild", "--runs-dir", str(runs), cwd=tmp_path)
    assert rebuild.returncode == 0, rebuild.stderr[-3000:]
    assert "1 job(s) relogged" in rebuild.stdout and list(runs.glob("mlflow.db.*.bak"))
    client = MlflowClient(tracking_uri=f"sqlite:///{db}")
    exp = client.get_experiment_by_name("store-test")
    runs_of = lambda kind: client.search_runs([exp.experiment_id], f"tags.`tbexp.kind` = '{kind}'")  # noqa: E731
    (case,) = runs_of("case")
    assert case.data.tags["tbexp.rebuilt"] == "true" and case.data.metrics["tests"] == 4
    tests = runs_of("test")
    assert Counter((t.data.tags["theta0_deg"], t.data.tags["repeat"]) for t in tests) == {
        ("3.3", "1"): 1, ("3.3", "2"): 1, ("8.6", "1"): 1, ("8.6", "2"): 1}
    # the relogged numbers are the cached ones
    cached = {(r.theta0_deg, r.repeat + 1): r.metrics["bandwidth"] for r in
              (ResultStore(runs / "cache" / "tests").get(k) for k in ResultStore(runs / "cache" / "tests").keys())  # noqa: SIM118 (not a dict)
              if not r.info.get("curve") and r.case == "case2" and "bandwidth" in r.metrics}
    for t in tests:
        key = (float(t.data.tags["theta0_deg"]), int(t.data.tags["repeat"]))
        if key in cached:
            assert t.data.metrics["bandwidth"] == cached[key]
    again = run_tbexp("store", "check", "--runs-dir", str(runs), cwd=tmp_path)
    assert again.returncode == 0 and f"MLflow store {db}: ok" in again.stdout


def _mount_tmpfs(path: Path, opts: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True).returncode == 0


def test_a_new_runs_dir_on_a_read_only_filesystem_fails_at_once_naming_it(tmp_path):
    """The issue's repro: SQLAlchemy retried for 164 s, then 'unable to open database file', no path."""
    ro = tmp_path / "ro"
    if not _mount_tmpfs(ro, "ro,size=1m"):
        pytest.skip("needs permission to mount a read-only tmpfs")
    try:
        runs = ro / "new" / "runs"
        out = _tbexp(["case=case2", "case.angles_deg=[8.6]", "progress=false", f"runs_dir={runs}",
                      f"hydra.run.dir={tmp_path / 'h'}"], tmp_path, check=False)
        assert out.returncode != 0
        assert f"runs_dir {runs} is not writable" in out.stderr
        assert "unable to open database file" not in out.stderr and "sqlalchemy" not in out.stderr.lower()
    finally:
        subprocess.run(["umount", "-l", str(ro)])


def test_an_existing_read_only_mlflow_db_is_refused_before_any_client(logged, tmp_path):
    runs = _copy_runs(logged, tmp_path / "runs")
    ro = tmp_path / "dbdir"
    if not _mount_tmpfs(ro, "size=4m"):
        pytest.skip("needs permission to mount a tmpfs")
    try:
        (ro / "mlflow.db").write_bytes((runs / "mlflow.db").read_bytes())
        subprocess.run(["mount", "-o", "remount,ro", str(ro)], check=True)
        with pytest.raises(StoreError, match=f"the folder of the MLflow store {ro} is not writable"):
            prepare(compose_cfg(JOB + [f"tracking.uri=sqlite:///{ro / 'mlflow.db'}"], runs_dir=runs))
    finally:
        subprocess.run(["umount", "-l", str(ro)])


# --- the result cache ------------------------------------------------------------------------------
def _entries(runs: Path) -> list[Path]:
    return sorted((runs / "cache" / "tests").glob("*/*/result.json"))


def test_a_damaged_cache_entry_is_recomputed_not_trusted(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[8.6]"]
    first = run_study(compose_cfg(ov, runs_dir=tmp_path))
    f = _entries(tmp_path)[0]
    doc = json.loads(f.read_text())
    good = doc["result"]["metrics"]["bandwidth"]
    doc["result"]["metrics"]["bandwidth"] = good * 2  # valid JSON, wrong number: a silent corruption
    f.write_text(json.dumps(doc))
    again = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert again.cached == len(first.results) - 1  # the damaged one was recomputed
    assert [r.metrics for r in again.results] == [r.metrics for r in first.results]
    assert json.loads(f.read_text())["result"]["metrics"]["bandwidth"] == good  # and rewritten whole


def test_a_damaged_figure_is_recomputed(tmp_path):
    ov = SMALL + ["tracking.enabled=false", "case=case2", "case.angles_deg=[8.6]", "figures.curve_points=0", "figures.per_angle=true"]
    run_study(compose_cfg(ov, runs_dir=tmp_path))
    pngs = sorted((tmp_path / "cache" / "tests").glob("*/*/figure-*.png"))
    assert pngs
    pngs[0].write_bytes(pngs[0].read_bytes()[:-10])
    store = ResultStore(tmp_path / "cache" / "tests")
    assert store.get(pngs[0].parent.name) is None and store.damaged == [pngs[0].parent.name]
    again = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert again.cached == 1 and store.get(pngs[0].parent.name) is not None


def test_an_entry_without_a_checksum_is_not_trusted(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[8.6]"]
    run_study(compose_cfg(ov, runs_dir=tmp_path))
    f = _entries(tmp_path)[0]
    f.write_text(json.dumps(json.loads(f.read_text())["result"]))  # the pre-checksum layout
    assert run_study(compose_cfg(ov, runs_dir=tmp_path)).cached == 1


def test_a_clock_jump_changes_nothing_the_cache_ignores_file_times(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[3.3,8.6]"]
    first = run_study(compose_cfg(ov, runs_dir=tmp_path))
    for when in (0, 4102444800):  # 1970 and 2100: the clock jumped back, then forward
        for p in tmp_path.rglob("*"):
            os.utime(p, (when, when), follow_symlinks=False)
        again = run_study(compose_cfg(ov, runs_dir=tmp_path))
        assert again.cached == len(again.results) == 4
        assert [r.metrics for r in again.results] == [r.metrics for r in first.results]
