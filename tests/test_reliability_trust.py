"""Issue 27 (trust): MLflow follows a retry, one writer per job, faults as one-line errors, nothing left RUNNING.

Every test runs the real ``tbexp`` command in a separate process against a real SQLite MLflow store,
with real plugins (``tests/fixtures``, installed as distribution metadata on ``PYTHONPATH``).
"""

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import default_sigint, descendants, kill_group, wait_until
from fixtures.plugin_packages import write_dist_info
from helpers import TBEXP, cached_count, run_tbexp, subprocess_env
from mlflow.entities import ViewType
from mlflow.tracking import MlflowClient

from tbexp.experiment.cache.results import ResultStore

pytestmark = pytest.mark.integration

TESTS = Path(__file__).resolve().parent
JOB = ["case=case2", "case.angles_deg=[8.6]", "repeats=2", "source.duration=40", "figures.curve_points=2",
       "figures.enabled=false", "progress=false", "tracking.experiment=trust"]


def _site(tmp_path: Path) -> Path:
    site = tmp_path / "site"
    write_dist_info(site, "tbexp-fixtures", "0.4", {n: f"fixtures.plugin_analyzers:{n}" for n in ("flaky", "swallows")})
    return site


def _env(tmp_path, env=None):
    e = subprocess_env(**(env or {}))
    e["PYTHONPATH"] = os.pathsep.join([str(_site(tmp_path)), str(TESTS), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return e


def _tbexp(args, tmp_path, *, env=None, timeout=600):
    e = _env(tmp_path, env)
    return run_tbexp(*args, cwd=tmp_path, env={**(env or {}), "PYTHONPATH": e["PYTHONPATH"]}, timeout=timeout)


def _runs(runs: Path, kind: str, view=ViewType.ACTIVE_ONLY):
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name("trust")
    return client.search_runs([exp.experiment_id], f"tags.`tbexp.kind` = '{kind}'", run_view_type=view,
                              max_results=5000)


def test_a_retry_that_changes_the_outcome_replaces_the_case_run_in_mlflow(tmp_path):
    runs, marker = tmp_path / "runs", tmp_path / "flaky-fails"
    marker.write_text("")
    args = [*JOB, "analyzers.run=[flaky]", f"runs_dir={runs}", f"hydra.run.dir={tmp_path / 'h'}"]
    first = _tbexp(args, tmp_path, env={"FLAKY_MARKER": str(marker)})
    assert first.returncode == 3, first.stderr[-3000:]
    (old,) = _runs(runs, "case")
    assert old.data.metrics["tests_failed"] == 2
    marker.unlink()
    again = _tbexp([*args, "retry_failed=true"], tmp_path, env={"FLAKY_MARKER": str(marker)})
    assert again.returncode == 0, again.stderr[-3000:]
    assert "already logged: reused" not in again.stdout and f"replaces run {old.info.run_id}" in again.stdout
    (new,) = _runs(runs, "case")
    assert new.info.run_id != old.info.run_id and new.data.metrics["tests_failed"] == 0
    tests = _runs(runs, "test")
    assert len(tests) == 2 and {t.info.status for t in tests} == {"FINISHED"}
    assert {t.data.tags["tbexp.case_run"] for t in tests} == {new.info.run_id}
    (gone,) = [r for r in _runs(runs, "case", ViewType.DELETED_ONLY) if r.info.run_id == old.info.run_id]
    assert gone.data.tags["tbexp.superseded_by"] == new.info.run_id and gone.info.status == "FINISHED"
    check = _tbexp(["store", "check", "--runs-dir", str(runs)], tmp_path)
    assert check.returncode == 0 and "0 mismatch" in check.stdout, check.stdout


def test_store_check_reports_a_case_run_the_cache_contradicts_and_rebuild_fixes_it(tmp_path):
    runs, marker = tmp_path / "runs", tmp_path / "flaky-fails"
    marker.write_text("")
    args = [*JOB, "analyzers.run=[flaky]", f"runs_dir={runs}", f"hydra.run.dir={tmp_path / 'h'}"]
    assert _tbexp(args, tmp_path, env={"FLAKY_MARKER": str(marker)}).returncode == 3
    marker.unlink()
    # the cache is retried without MLflow: the logged case run now says what no longer holds
    fixed = _tbexp([*args, "retry_failed=true", "tracking.enabled=false"], tmp_path)
    assert fixed.returncode == 0, fixed.stderr[-3000:]
    check = _tbexp(["store", "check", "--runs-dir", str(runs)], tmp_path)
    assert check.returncode == 3, check.stdout
    assert "says tests_failed=2, the cache 0 of 2" in check.stdout and "1 mismatch(es)" in check.stdout
    rebuilt = _tbexp(["store", "rebuild", "--runs-dir", str(runs)], tmp_path)
    assert rebuilt.returncode == 0, rebuilt.stdout + rebuilt.stderr[-2000:]
    check = _tbexp(["store", "check", "--runs-dir", str(runs)], tmp_path)
    assert check.returncode == 0 and "0 mismatch" in check.stdout, check.stdout
    (case,) = _runs(runs, "case")
    assert case.data.metrics["tests_failed"] == 0


def _cached(runs: Path) -> list:
    store = ResultStore(runs / "cache" / "tests")
    return [store.get(k) for k in store.keys()]  # noqa: SIM118 (a ResultStore, not a dict)


def test_a_plugin_that_swallows_the_timeout_is_stopped_at_the_deadline_and_the_curves_do_not_run_it(tmp_path):
    runs = tmp_path / "runs"
    out = _tbexp([*JOB, "repeats=1", "analyzers.run=[swallows,bandwidth,storage_time,tb_product,input_energy]",
                  "timeout=3", "tracking.enabled=false", "figures.enabled=true", "figures.per_angle=false",
                  f"runs_dir={runs}", f"hydra.run.dir={tmp_path / 'h'}"],
                 tmp_path)
    assert out.returncode == 3, out.stderr[-3000:]
    results = _cached(runs)
    (test,) = [r for r in results if r.theta0_deg == 8.6]
    curve = [r for r in results if r is not test]
    assert "timeout of 3 s while analyzer 'swallows' was running" in test.errors["timeout"]
    assert "swallows" in test.tracebacks["timeout"]  # where it was stopped
    assert set(test.errors) == {"timeout"}
    assert len(curve) == 4 and all(r.ok for r in curve)  # two curves of 2 points, without the plugin
    assert not any(k.startswith("swallows") for r in curve for k in r.metrics)


def test_ctrl_c_ends_the_study_even_when_a_plugin_swallows_it(tmp_path):
    runs = tmp_path / "runs"
    cmd = [*TBEXP, *JOB, "repeats=2", "analyzers.run=[swallows]", "tracking.enabled=false",
           f"runs_dir={runs}", f"hydra.run.dir={tmp_path / 'h'}"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=default_sigint)
    try:
        t0 = time.monotonic()
        # the test's own process (tbexp forks it); today's main has none: interrupt after a while anyway
        wait_until(lambda: descendants(proc.pid) or time.monotonic() > t0 + 90 or proc.poll() is not None)
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole foreground group
        _, err = proc.communicate(timeout=600)
    finally:
        kill_group(proc)
    assert proc.returncode == 130, err[-3000:]
    assert cached_count(runs) == 0  # the swallowed interrupt did not let the plugin finish a test


def test_two_identical_sweeps_at_once_log_every_job_once_and_a_sweep_that_skipped_one_exits_5(tmp_path):
    runs = tmp_path / "runs"
    # the same command twice, from one folder, at once: the same Hydra sweep folder when started in one second
    cmd = [*TBEXP, "-m", *JOB, "case.angles_deg=[3.3,8.6]", "seed=0,1",
           f"runs_dir={runs}"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, start_new_session=True) for _ in range(2)]
    try:
        outs = [p.communicate(timeout=900) for p in procs]
    finally:
        for p in procs:
            kill_group(p)
    for p, (out, err) in zip(procs, outs, strict=True):
        assert p.returncode in (0, 5), (out[-2000:], err[-3000:])
        skipped = "is being run and logged to" in out + err
        assert (p.returncode == 5) == skipped  # never 0 for a job it did not run
        if skipped:  # it says which job it skipped, and why
            assert "skipped (exit 5): job case2" in out + err
    cases = _runs(runs, "case")
    assert sorted(c.data.params["seed"] for c in cases) == ["0", "1"]  # each job exactly once
    assert len({c.data.tags["mlflow.parentRunId"] for c in cases}) == 1  # under one sweep run
    tests = _runs(runs, "test")
    assert len(tests) == 8 and len({(t.data.tags["tbexp.case_run"], t.data.tags["tbexp.test_key"]) for t in tests}) == 8
    every = _runs(runs, "case") + tests + _runs(runs, "sweep")
    assert not [r for r in every if r.info.status == "RUNNING"]


def _mount_tmpfs(path: Path, opts: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    return subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True).returncode == 0


def _fill(d: Path) -> None:
    """Write into ``d`` until its file system is full."""
    with open(d / "filler", "wb", buffering=0) as fh:
        for size in (65536, 512, 1):
            try:
                while True:
                    fh.write(b"\0" * size)
            except OSError:
                pass


def _one_error_line(out) -> str:
    """The run's error: exactly one line saying ``tbexp: error:``, no traceback, no internal error."""
    text = out.stdout + out.stderr
    assert "internal error" not in text and "Traceback" not in text, text[-3000:]
    lines = [ln for ln in text.splitlines() if "tbexp: error:" in ln]
    assert len(lines) == 1, text[-3000:]
    return lines[0]


def test_a_read_only_runs_dir_is_one_line_and_exit_2(tmp_path):
    ro = tmp_path / "ro"
    if not _mount_tmpfs(ro, "ro,size=1m"):
        pytest.skip("needs permission to mount a read-only tmpfs")
    try:  # Hydra's own folder is under runs_dir too (the default): the first write is Hydra's
        out = _tbexp([*JOB, f"runs_dir={ro / 'runs'}"], tmp_path)
        assert out.returncode == 2
        assert "Read-only file system" in _one_error_line(out)
    finally:
        subprocess.run(["umount", "-l", str(ro)])


def test_a_tracking_uri_mlflow_cannot_use_is_one_line_naming_it_and_exit_2(tmp_path):
    out = _tbexp([*JOB, f"runs_dir={tmp_path / 'runs'}", f"hydra.run.dir={tmp_path / 'h'}"], tmp_path,
                 env={"MLFLOW_TRACKING_URI": "garbage://x"})
    assert out.returncode == 2
    assert "MLFLOW_TRACKING_URI='garbage://x': no MLflow store of scheme 'garbage'" in _one_error_line(out)
    assert cached_count(tmp_path / "runs") == 0  # refused before any test


def test_an_explicit_tracking_uri_wins_over_the_environment(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mine.db'}"
    out = _tbexp([*JOB, "repeats=1", f"tracking.uri={uri}", f"runs_dir={tmp_path / 'runs'}",
                  f"hydra.run.dir={tmp_path / 'h'}"], tmp_path, env={"MLFLOW_TRACKING_URI": "garbage://x"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "mine.db").exists() and f"in {uri}" in out.stdout


def test_a_disk_full_while_the_store_is_created_leaves_no_half_store(tmp_path):
    small = tmp_path / "small"
    if not _mount_tmpfs(small, "size=64k"):  # room for the probe files, not for a store
        pytest.skip("needs permission to mount a small tmpfs")
    try:
        uri = f"sqlite:///{small / 'mlflow.db'}"
        args = [*JOB, "repeats=1", f"tracking.uri={uri}", f"runs_dir={tmp_path / 'runs'}",
                f"hydra.run.dir={tmp_path / 'h'}"]
        out = _tbexp(args, tmp_path)
        assert out.returncode == 2, out.stderr[-3000:]
        assert f"cannot create the MLflow store {small / 'mlflow.db'}" in _one_error_line(out)
        assert not list(small.iterdir())  # nothing half-made
        assert cached_count(tmp_path / "runs") == 0
        subprocess.run(["mount", "-o", "remount,size=64m", str(small)], check=True)  # space freed
        again = _tbexp(args, tmp_path)
        assert again.returncode == 0, again.stderr[-3000:]
    finally:
        subprocess.run(["umount", "-l", str(small)])


def test_a_disk_full_at_job_start_is_one_line_and_exit_2(tmp_path):
    full = tmp_path / "full"
    if not _mount_tmpfs(full, "size=256k"):
        pytest.skip("needs permission to mount a small tmpfs")
    try:
        _fill(full)
        out = _tbexp([*JOB, f"runs_dir={full / 'runs'}"], tmp_path)
        assert out.returncode == 2
        assert "No space left on device" in _one_error_line(out)
    finally:
        subprocess.run(["umount", "-l", str(full)])


def test_no_run_is_left_running_after_kill_9_and_a_rerun_not_even_a_deleted_one(tmp_path):
    runs = tmp_path / "runs"
    args = [*JOB, "case.angles_deg=[3.3,8.6]", "repeats=4", f"runs_dir={runs}", f"hydra.run.dir={tmp_path / 'h'}"]
    proc = subprocess.Popen([*TBEXP, *args], cwd=tmp_path, env=_env(tmp_path),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_until(lambda: cached_count(runs) >= 1 or proc.poll() is not None)
        assert proc.poll() is None, "the job finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        kill_group(proc)
    (killed,) = _runs(runs, "case")
    assert killed.info.status == "RUNNING"  # what kill -9 leaves
    again = _tbexp(args, tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    every = _runs(runs, "case", ViewType.ALL) + _runs(runs, "test", ViewType.ALL)
    assert not [r for r in every if r.info.status == "RUNNING"]
    (old,) = [r for r in every if r.info.run_id == killed.info.run_id]
    assert old.info.status == "KILLED" and old.info.lifecycle_stage == "deleted"
    assert len(_runs(runs, "test")) == 8
