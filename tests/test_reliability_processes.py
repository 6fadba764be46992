"""No orphans, no double writers: process groups, workers that die with their parent, job locks."""

import json
import os
import signal
import subprocess
import sys
import textwrap
from collections import Counter
from pathlib import Path

import pytest
from conftest import READY_BUDGET, alive, descendants, group_members, kill_group, start_mlflow_server, wait_until
from helpers import TBEXP
from mlflow.tracking import MlflowClient

from tbexp.errors import StoreError
from tbexp.experiment.cache.locks import job_lock, lock_file

TESTS = Path(__file__).resolve().parent


def _env():
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    return env


def _cached(runs: Path) -> int:
    return len(list((runs / "cache" / "tests").glob("*/*/result.json")))


@pytest.mark.integration
def test_a_failing_server_fixture_kills_the_whole_process_group(tmp_path):
    """The issue: a fixture that timed out killed only the parent; 10 mlflow children ran on for 55 minutes."""
    with pytest.raises(RuntimeError, match="the test body failed"), start_mlflow_server(tmp_path) as (_, proc):
        pgid = proc.pid
        assert len(group_members(pgid)) >= 2  # mlflow server + uvicorn (+ job runner, huey consumers)
        raise RuntimeError("the test body failed")
    assert group_members(pgid) == []


def _holder(runs: Path, store: str, key: str) -> subprocess.Popen:
    code = textwrap.dedent(f"""
        import sys, time
        from tbexp.experiment.cache.locks import job_lock
        with job_lock({str(runs)!r}, {store!r}, {key!r}):
            print("held", flush=True)
            time.sleep(3600)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, start_new_session=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_a_job_held_by_a_live_process_is_refused_naming_that_process(tmp_path):
    p = _holder(tmp_path, "sqlite:///s.db", "jobkey")
    try:
        with (pytest.raises(StoreError, match=rf"is being run and logged to sqlite:///s.db by process {p.pid} "),
              job_lock(tmp_path, "sqlite:///s.db", "jobkey", label="case2")):
            pass
        with job_lock(tmp_path, "sqlite:///other.db", "jobkey"):  # the same job on another store: free
            pass
    finally:
        kill_group(p)


def test_a_rerun_waits_for_the_live_holder_when_asked_to(tmp_path):
    p = _holder(tmp_path, "s", "k")
    import threading

    threading.Timer(1.0, lambda: os.killpg(p.pid, signal.SIGKILL)).start()
    try:
        with job_lock(tmp_path, "s", "k", wait=READY_BUDGET) as f:
            assert json.loads(f.read_text())["pid"] == os.getpid()
    finally:
        kill_group(p)


def test_the_lock_of_a_killed_process_is_free_at_once_whatever_its_file_says(tmp_path):
    p = _holder(tmp_path, "s", "k")
    kill_group(p)
    f = lock_file(tmp_path, "s", "k")
    assert json.loads(f.read_text())["pid"] == p.pid  # the dead holder's PID is still written there
    os.utime(f, (4102444800, 4102444800))  # and a clock jump changes nothing
    with job_lock(tmp_path, "s", "k"):
        pass


def test_pool_workers_die_with_their_parent(tmp_path):
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(TESTS)!r})
        from helpers import compose_cfg
        from tbexp.experiment.run.runner import run_study
        run_study(compose_cfg(["case=case3", "case.angles_deg=[3.3,6.9]", "repeats=40", "source.duration=120",
                               "workers=2", "tracking.enabled=false", "figures.enabled=false", "progress=false"],
                              runs_dir={str(tmp_path / 'runs')!r}))
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True)
    try:
        # the first test runs in the parent (the workers are forked warm), the next ones in the pool
        wait_until(lambda: _cached(tmp_path / "runs") >= 2 or proc.poll() is not None)
        workers = descendants(proc.pid)
        assert proc.poll() is None and len(workers) >= 2
        os.kill(proc.pid, signal.SIGKILL)  # only the parent
        proc.wait()
        wait_until(lambda: not any(alive(w) for w in workers))
        n = _cached(tmp_path / "runs")
        assert n < 80  # they stopped: the study was not finished by orphans
    finally:
        kill_group(proc)


def _tests_logged(runs: Path, experiment: str):
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name(experiment)
    find = lambda kind: client.search_runs([exp.experiment_id], f"tags.`tbexp.kind` = '{kind}'",  # noqa: E731
                                           max_results=5000)
    return find("test"), find("angle"), find("case"), client.search_runs([exp.experiment_id], "", max_results=5000)


@pytest.mark.integration
def test_kill_9_under_the_joblib_launcher_then_an_immediate_rerun_logs_every_test_once(tmp_path):
    """The issue's repro: loky workers outlived the killed launcher; 336 test runs for 256 tests."""
    runs = tmp_path / "runs"
    cmd = [*TBEXP, "-m", "case=case1,case2,case3", "case.angles_deg=[3.3,6.9]",
           "repeats=2", "source.duration=60", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
           "tracking.experiment=joblib-kill", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
           f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        wait_until(lambda: _cached(runs) >= 3 or proc.poll() is not None)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        orphans = descendants(proc.pid)
        assert orphans  # the loky workers
        os.kill(proc.pid, signal.SIGKILL)  # the launching process only, as a crash or the OOM killer does
        proc.wait()
        wait_until(lambda: not any(alive(w) for w in orphans))
        assert _cached(runs) < 3 * (4 + 2)  # the workers died with it: nobody finished the sweep behind our back
        out = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=READY_BUDGET)
        assert out.returncode == 0, out.stderr[-3000:]
    finally:
        kill_group(proc)
    tests, angles, cases, every = _tests_logged(runs, "joblib-kill")
    ident = Counter((r.data.tags["case"], r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in tests)
    assert len(ident) == 3 * 2 * 2 and set(ident.values()) == {1}
    assert len(angles) == 6 and len(cases) == 3
    assert not [r for r in every if r.info.status == "RUNNING"]


@pytest.mark.integration
def test_two_processes_running_the_same_job_never_log_it_twice(tmp_path):
    runs = tmp_path / "runs"
    args = ["case=case3", "case.angles_deg=[3.3,6.9]", "repeats=3", "source.duration=60", "figures.curve_points=2",
            "progress=false", f"runs_dir={runs}", "tracking.experiment=twice"]
    procs = [subprocess.Popen([*TBEXP, *args, f"hydra.run.dir={tmp_path / f'h{i}'}"],
                              cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              start_new_session=True) for i in range(2)]
    try:
        outs = [p.communicate(timeout=READY_BUDGET) for p in procs]
    finally:
        for p in procs:
            kill_group(p)
    codes = [p.returncode for p in procs]
    assert 0 in codes
    for p, (_, err) in zip(procs, outs, strict=False):
        if p.returncode != 0:  # refused while the other held the job, naming it
            assert "is being run and logged to" in err and "by process" in err, err[-2000:]
    tests, angles, cases, every = _tests_logged(runs, "twice")
    ident = Counter((r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in tests)
    assert len(ident) == 6 and set(ident.values()) == {1} and len(cases) == 1
    assert not [r for r in every if r.info.status == "RUNNING"]
