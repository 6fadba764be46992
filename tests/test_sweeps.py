"""Sweeps that resume and survive faults: kill -9, hanging plugins, MLflow going away, bad disks."""

import json
import os
import signal
import subprocess
import sys
from collections import Counter
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest
from conftest import READY_BUDGET, free_port, kill_group, start_mlflow_server, wait_until
from helpers import SMALL, TBEXP, cached_count, compose_cfg, subprocess_env
from mlflow.tracking import MlflowClient

from tbexp.analyzers import AnalysisPlan, available_analyzers, load_analyzers
from tbexp.errors import StoreError
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import prepare

FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false"]


_env, _cached = subprocess_env, cached_count


@pytest.mark.timeout(READY_BUDGET)  # without the per-test timeout the plugin hangs for ever
def test_a_hanging_plugin_is_stopped_by_the_timeout_and_the_sweep_goes_on(tmp_path):
    study = prepare(compose_cfg(FAST + ["case=case2", "case.angles_deg=[8.6]", "timeout=1.5"], runs_dir=tmp_path))
    table = dict(available_analyzers())
    table.update(load_analyzers([EntryPoint("hangs", "fixtures.plugin_analyzers:hangs", "tbexp.analyzers")]))
    study.plan = AnalysisPlan.build(["tb_product", "hangs"], table=table)
    out = run_study(study.cfg, study=study)
    assert len(out.results) == 2
    for r in out.results:
        assert "timeout" in r.errors and "1.5 s" in r.errors["timeout"]
        assert "bandwidth" in r.metrics  # what completed before the hang is kept


def test_a_rerun_reuses_every_completed_test(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[3.3,8.6]"]
    first = run_study(compose_cfg(ov, runs_dir=tmp_path))
    again = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert first.cached == 0 and again.cached == len(again.results) == 4
    assert [r.metrics for r in first.results] == [r.metrics for r in again.results]
    forced = run_study(compose_cfg(ov + ["force=true"], runs_dir=tmp_path))
    assert forced.cached == 0


def test_a_changed_parameter_is_not_taken_from_the_cache(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[8.6]"]
    run_study(compose_cfg(ov, runs_dir=tmp_path))
    other = run_study(compose_cfg(ov + ["case.barrier.restitution=0.5"], runs_dir=tmp_path))
    assert other.cached == 0
    other = run_study(compose_cfg(ov + ["analyzers.params.tb_product.normalization=1.8"], runs_dir=tmp_path))
    assert other.cached == 0


def _sweep_args(runs: Path, tmp: Path, name: str):
    return ["-m", "case=case2,case3", "case.angles_deg=[3.3,6.9]", "repeats=4", "source.duration=60",
            "figures.curve_points=2", "progress=false", f"runs_dir={runs}", f"tracking.experiment={name}",
            f"hydra.sweep.dir={tmp / ('sweep-' + runs.name)}"]


def _test_runs(runs: Path, name: str):
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name(name)
    tests = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'test'", max_results=5000)
    angles = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'angle'", max_results=5000)
    return tests, angles


#: The sweep through the real CLI, paused for good right after its ``after``-th result is kept
#: (a marker file says so). Without the pause the kill raced the sweep: Case 3's tests take
#: ~80 ms each and a record ends 5 s after the pendulum rests (``source.duration`` is only a
#: maximum), so the last 9 results were cached within ~0.6 s of the threshold, and a busy
#: machine's poll-then-kill often landed after them (all 24 cached, the sweep still logging).
PAUSED_SWEEP = r"""
import sys, time
from pathlib import Path
from tbexp.experiment.cache.results import ResultStore
marker, after = Path(sys.argv[1]), int(sys.argv[2])
put, count = ResultStore.put, [0]
def put_then_pause(self, result):
    put(self, result)
    count[0] += 1
    if count[0] == after:
        marker.write_text(str(after))
        while True:
            time.sleep(1)
ResultStore.put = put_then_pause
from tbexp.cli import main
sys.exit(main(sys.argv[3:]))
"""


@pytest.mark.integration
def test_kill_9_in_the_middle_of_a_sweep_then_a_rerun_logs_every_test_exactly_once(tmp_path):
    runs = tmp_path / "killed"
    args = _sweep_args(runs, tmp_path, "resume")
    paused = tmp_path / "paused"
    proc = subprocess.Popen([sys.executable, "-c", PAUSED_SWEEP, str(paused), str(8 + 4 + 3), *args], cwd=tmp_path,
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_until(lambda: paused.exists() or proc.poll() is not None)  # case2 (+ curves) done, case3 under way
        assert proc.poll() is None, "the sweep ended before it reached the kill"
        os.killpg(proc.pid, signal.SIGKILL)  # kill -9: no handler, no cleanup, runs left RUNNING
        proc.wait(timeout=READY_BUDGET)
    finally:
        kill_group(proc)
    cmd = [*TBEXP, *args]
    done_before = _cached(runs)
    assert done_before == 8 + 4 + 3 < 8 + 4 + 8 + 4  # it really was interrupted, mid-job
    out = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=READY_BUDGET)
    assert out.returncode == 0, out.stderr[-3000:]
    tests, angles = _test_runs(runs, "resume")
    ident = Counter((r.data.tags["case"], r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in tests)
    assert len(ident) == 16 and set(ident.values()) == {1}
    # the same numbers as an uninterrupted sweep
    ref = tmp_path / "uninterrupted"
    out = subprocess.run([*TBEXP, *_sweep_args(ref, tmp_path, "resume")], cwd=tmp_path,
                         env=_env(), capture_output=True, text=True, timeout=READY_BUDGET)
    assert out.returncode == 0, out.stderr[-3000:]
    _, ref_angles = _test_runs(ref, "resume")
    got = {(r.data.tags["case"], r.data.tags["theta0_deg"]): r.data.metrics for r in angles}
    want = {(r.data.tags["case"], r.data.tags["theta0_deg"]): r.data.metrics for r in ref_angles}
    assert got.keys() == want.keys()
    for k in want:
        for m in ("bandwidth_mean", "storage_time_std", "tb_product_normalized_mean", "input_energy_mean"):
            assert got[k][m] == want[k][m]


@pytest.mark.integration
def test_a_rerun_of_a_finished_sweep_logs_nothing_twice(tmp_path):
    runs = tmp_path / "runs"
    cmd = [*TBEXP, "-m", "case=case1,case2", "case.angles_deg=[3.3]", "repeats=2",
           "source.duration=40", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
           "tracking.experiment=twice", f"hydra.sweep.dir={tmp_path / 'sw'}"]
    for _ in range(2):  # the normal path both times (not the rerun memo, tests/test_cli_memo.py)
        out = subprocess.run(cmd, cwd=tmp_path, env=_env(TBEXP_RERUN="full"), capture_output=True, text=True,
                             timeout=READY_BUDGET)
        assert out.returncode == 0, out.stderr[-3000:]
    tests, angles = _test_runs(runs, "twice")
    assert len(tests) == 4 and len(angles) == 2


@pytest.mark.integration
def test_mlflow_server_lost_mid_sweep_keeps_every_result_and_a_rerun_logs_them(tmp_path):
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    runs = tmp_path / "runs"
    cmd = [*TBEXP, "case=case3", "case.angles_deg=[3.3,6.9]", "repeats=4",
           "source.duration=60", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
           "tracking.experiment=lost", f"hydra.run.dir={tmp_path / 'h'}"]
    with start_mlflow_server(tmp_path, port) as (_, srv):
        job = subprocess.Popen(cmd, cwd=tmp_path, env=_env(MLFLOW_TRACKING_URI=url), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            wait_until(lambda: _cached(runs) >= 1 or job.poll() is not None)
        finally:
            kill_group(srv)  # the server dies while the tests run
    try:
        _, err = job.communicate(timeout=READY_BUDGET)
    finally:
        kill_group(job)
    assert job.returncode != 0
    assert "kept in" in err and str(runs / "cache") in err  # says where the results are
    assert _cached(runs) == 8 + 2 + 2  # the tests, the model curve and the curve as measured
    with start_mlflow_server(tmp_path, port):
        out = subprocess.run(cmd, cwd=tmp_path, env=_env(MLFLOW_TRACKING_URI=url), capture_output=True, text=True,
                             timeout=READY_BUDGET)
        assert out.returncode == 0, out.stderr[-3000:]
        assert "(8 cached, 0 failed)" in out.stdout  # nothing recomputed
        client = MlflowClient(tracking_uri=url)
        exp = client.get_experiment_by_name("lost")
        tests = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'test'")
        assert len(tests) == 8


def _mount_tmpfs(path: Path, opts: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True)
    return r.returncode == 0


def test_a_read_only_runs_folder_is_a_clear_error_before_any_test(tmp_path):
    ro = tmp_path / "ro"
    if not _mount_tmpfs(ro, "ro,size=1m"):
        pytest.skip("needs permission to mount a read-only tmpfs")
    try:
        with pytest.raises(StoreError, match="not writable"):
            run_study(compose_cfg(FAST + ["case=case2", "case.angles_deg=[8.6]"], runs_dir=ro / "runs"))
    finally:
        subprocess.run(["umount", str(ro)])


def test_a_full_disk_is_a_clear_error_and_leaves_no_corrupted_result(tmp_path):
    small = tmp_path / "small"
    if not _mount_tmpfs(small, "size=48k"):
        pytest.skip("needs permission to mount a small tmpfs")
    try:
        cfg = compose_cfg(FAST + ["case=case2", "case.angles_deg=[1.0,3.3,5.1,8.6]",
                                   "repeats=8"], runs_dir=small / "runs")
        with pytest.raises(StoreError, match="No space left"):
            run_study(cfg)
        files = list((small / "runs" / "cache" / "tests").glob("*/*/result.json"))
        assert files  # some tests were persisted before the disk filled up
        for f in files:
            json.loads(f.read_text())  # every persisted result is whole
    finally:
        subprocess.run(["umount", str(small)])


@pytest.mark.integration
def test_a_sweep_through_the_submitit_launcher_local_executor(tmp_path):
    runs = tmp_path / "runs"
    cmd = [*TBEXP, "-m", "case=case1,case2", "case.angles_deg=[3.3]", "repeats=2",
           "source.duration=40", "figures.curve_points=2", "progress=false", f"runs_dir={runs}",
           "tracking.experiment=submitit", "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10",
           f"hydra.sweep.dir={tmp_path / 'sw'}"]
    out = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=READY_BUDGET)
    assert out.returncode == 0, out.stderr[-3000:]
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name("submitit")
    cases = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'case'")
    assert sorted(r.data.tags["case"] for r in cases) == ["case1", "case2"]
    (sweep,) = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'sweep'")
    assert {r.data.tags["mlflow.parentRunId"] for r in cases} == {sweep.info.run_id}
