"""Faults mid-sweep: SIGTERM/SIGINT, a full disk while logging, the server dying under joblib, shared sweep dirs."""

import os
import re
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from conftest import (
    READY_BUDGET,
    alive,
    default_sigint,
    descendants,
    free_port,
    kill_group,
    start_mlflow_server,
    wait_until,
)
from helpers import TBEXP, cached_count, subprocess_env
from mlflow.tracking import MlflowClient

pytestmark = pytest.mark.integration


_env, _cached = subprocess_env, cached_count


def _store(uri: str, experiment: str):
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    every = client.search_runs([exp.experiment_id], "", max_results=5000)
    kind = lambda k: [r for r in every if r.data.tags.get("tbexp.kind") == k]  # noqa: E731
    return kind, every


def _run(cmd, cwd, env):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=READY_BUDGET)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_sweep_then_a_rerun_logs_every_test_once_and_leaves_no_run_running(sig, tmp_path):
    runs = tmp_path / "runs"
    # 2 cases x 2 angles x 30 repeats of 600 s records: seconds of work after the third result,
    # so the signal lands mid-sweep (12 tests of 60 s were all done within milliseconds of it)
    repeats = 30
    cmd = [*TBEXP, "-m", "case=case2,case3", "case.angles_deg=[3.3,6.9]",
           f"repeats={repeats}", "source.duration=600", "figures.curve_points=2", "progress=false", "workers=2",
           f"runs_dir={runs}",
           "tracking.experiment=signalled", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=default_sigint)
    try:
        wait_until(lambda: _cached(runs) >= 3 or proc.poll() is not None)
        assert proc.poll() is None, "the sweep finished before the signal"
        pool = descendants(proc.pid)
        os.kill(proc.pid, sig)  # to the main process only, as `kill` or systemd does
        _, err = proc.communicate(timeout=READY_BUDGET)
        assert proc.returncode != 0
        assert "KeyboardInterrupt" in err or "nterrupt" in err
        wait_until(lambda: not any(alive(p) for p in pool))  # the pool was torn down, no worker left
        kept = _cached(runs)
        assert 3 <= kept < 2 * 2 * repeats  # completed tests were kept, the sweep did not finish
        out = _run(cmd, tmp_path, _env())
        assert out.returncode == 0, out.stderr[-3000:]
    finally:
        kill_group(proc)
    kind, every = _store(f"sqlite:///{runs / 'mlflow.db'}", "signalled")
    ident = Counter((r.data.tags["case"], r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in kind("test"))
    assert len(ident) == 2 * 2 * repeats and set(ident.values()) == {1}
    assert len(kind("case")) == 2 and len(kind("sweep")) == 1
    assert not [r for r in every if r.info.status == "RUNNING"]


def _mount_tmpfs(path: Path, opts: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True).returncode == 0


def test_the_disk_filling_up_during_mlflow_logging_keeps_every_result_and_a_rerun_logs_them(tmp_path):
    probe = tmp_path / "probe"
    code = (f"from tbexp.tracking.mlflow_tracker import Tracker; "
            f"Tracker('sqlite:///{probe / 'mlflow.db'}', 'full', {str(tmp_path / 'probe-runs')!r})")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=READY_BUDGET)
    empty_store = (probe / "mlflow.db").stat().st_size  # what a new store takes, measured with this MLflow
    small = tmp_path / "small"
    if not _mount_tmpfs(small, f"size={empty_store // 1024 + 64}k"):
        pytest.skip("needs permission to mount a small tmpfs")
    try:
        runs = tmp_path / "runs"  # the cache has room; only the MLflow store fills up
        uri = f"sqlite:///{small / 'mlflow.db'}"
        cmd = [*TBEXP, "case=case2", "case.angles_deg=[3.3,8.6]", "repeats=8",
               "source.duration=40", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
               f"tracking.uri={uri}", "tracking.experiment=full", f"hydra.run.dir={tmp_path / 'h'}"]
        out = _run(cmd, tmp_path, _env())
        assert out.returncode != 0
        assert f"MLflow logging to {uri} failed" in out.stderr and f"every test is kept in {runs / 'cache'}" in out.stderr
        assert _cached(runs) == 16 + 2 + 2  # the tests, the model curve and the curve as measured
        subprocess.run(["mount", "-o", "remount,size=64m", str(small)], check=True)  # space freed
        out = _run(cmd, tmp_path, _env())
        assert out.returncode == 0, out.stderr[-3000:]
        assert "(16 cached, 0 failed)" in out.stdout  # nothing recomputed
        kind, every = _store(uri, "full")
        ident = Counter((r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in kind("test"))
        assert len(ident) == 16 and set(ident.values()) == {1} and len(kind("case")) == 1
        assert not [r for r in every if r.info.status == "RUNNING"]
    finally:
        subprocess.run(["umount", "-l", str(small)])  # lazy: this process may still hold the db open


@pytest.mark.slow  # ~7 min on a loaded 2-core machine (two server starts, 4 loky workers): `make test-all`
def test_the_server_dying_mid_job_under_joblib_with_4_workers_loses_nothing_and_leaves_no_orphan(tmp_path):
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    runs = tmp_path / "runs"
    cmd = [*TBEXP, "-m", "case=case2,case3", "seed=1,2", "case.angles_deg=[3.3,6.9]",
           "repeats=2", "source.duration=60", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
           "tracking.experiment=died", "hydra/launcher=joblib", "hydra.launcher.n_jobs=4",
           f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    srv_dir = tmp_path / "server"
    with start_mlflow_server(srv_dir, port) as (_, srv):
        job = subprocess.Popen(cmd, cwd=tmp_path, env=_env(MLFLOW_TRACKING_URI=url), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            wait_until(lambda: _cached(runs) >= 1 or job.poll() is not None)
            workers = descendants(job.pid)
        finally:
            kill_group(srv)  # the server dies while the jobs run
    try:
        _, err = job.communicate(timeout=READY_BUDGET)
        assert job.returncode != 0
        assert "kept in" in err and str(runs / "cache") in err  # says where the results are
        wait_until(lambda: not any(alive(w) for w in workers))  # no loky worker outlives the launcher
    finally:
        kill_group(job)
    kept = _cached(runs)
    assert kept >= 1
    with start_mlflow_server(srv_dir, port):
        out = _run(cmd, tmp_path, _env(MLFLOW_TRACKING_URI=url))
        assert out.returncode == 0, out.stderr[-3000:]
        assert sum(int(n) for n in re.findall(r"\((\d+) cached", out.stdout)) >= 1  # completed tests reused
        kind, every = _store(url, "died")
        ident = Counter((r.data.tags["case"], r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in kind("test"))
        assert len(ident) == 8 and set(ident.values()) == {2}  # two seeds, each test once
        assert len(kind("case")) == 4 and len(kind("sweep")) == 1
        assert not [r for r in every if r.info.status == "RUNNING"]


def test_two_sweeps_sharing_a_hydra_sweep_dir_keep_their_stores_apart(tmp_path):
    """The issue: one store had a case run parented to a run of the other store, and a sweep left RUNNING."""
    shared = tmp_path / "shared-sweep"
    procs = {}
    for name in ("A", "B"):
        runs = tmp_path / name
        cmd = [*TBEXP, "-m", "case=case1,case2", "case.angles_deg=[3.3]", "repeats=2",
               "source.duration=40", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
               "tracking.experiment=shared", f"hydra.sweep.dir={shared}"]
        procs[name] = subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                       text=True, start_new_session=True)
    try:
        for p in procs.values():
            _, err = p.communicate(timeout=READY_BUDGET)
            assert p.returncode == 0, err[-3000:]
    finally:
        for p in procs.values():
            kill_group(p)
    for name in ("A", "B"):
        kind, every = _store(f"sqlite:///{tmp_path / name / 'mlflow.db'}", "shared")
        (sweep,) = kind("sweep")
        cases = kind("case")
        assert len(cases) == 2
        assert {c.data.tags["mlflow.parentRunId"] for c in cases} == {sweep.info.run_id}
        assert sweep.info.status == "FINISHED"
        assert not [r for r in every if r.info.status == "RUNNING"]
    assert not (shared / "tbexp_sweep.json").exists()  # sweep state lives under runs_dir
    assert list((tmp_path / "A" / "sweeps").glob("*/*.json")) and list((tmp_path / "B" / "sweeps").glob("*/*.json"))
