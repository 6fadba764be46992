"""Real ``tbexp`` runs (subprocesses, tiny studies): exit codes, the job log, runs_dir, multiruns."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers import TBEXP, cached_count, interrupt_after_first_result
from test_cli import error_lines, tbexp

BASE = ["case=case2", "repeats=1", "tracking=none", "figures.enabled=false"]
TINY = [*BASE, "case.angles_deg=[3.3]"]
#: 0.01 deg: the pendulum sticks at release (friction beats the spring), so the envelope fails
STUCK = "case.angles_deg=[0.01]"


def outcomes(root: Path) -> list[dict]:
    return [json.loads(f.read_text()) for f in sorted(root.rglob("tbexp_outcome.json"))]


def test_a_run_that_succeeds_exits_0_and_its_job_log_holds_the_table(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out = tbexp(*TINY, f"runs_dir={tmp_path / 'elsewhere'}", cwd=cwd)
    assert out.returncode == 0, out.stderr
    assert "Δω (rad/s)" in out.stdout and "   3.30 " in out.stdout  # still on the terminal
    (log,) = (tmp_path / "elsewhere" / "hydra").glob("*/*/tbexp.log")
    text = log.read_text()
    assert "[tbexp][INFO] - case2: 1 tests (0 cached, 0 failed)" in text
    assert "Δω (rad/s)" in text and "   3.30 " in text and "timings (s):" in text


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (docs/testing.md)
def test_runs_dir_moves_the_hydra_output_too(tmp_path):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out = tbexp(*TINY, f"runs_dir={tmp_path / 'elsewhere'}", cwd=cwd)
    assert out.returncode == 0, out.stderr
    assert list(cwd.iterdir()) == []  # no runs/hydra in the launch directory
    (cfg,) = (tmp_path / "elsewhere" / "hydra").glob("*/*/.hydra/config.yaml")
    assert "restitution: 0.6" in cfg.read_text()


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (docs/testing.md)
def test_without_runs_dir_the_hydra_output_is_under_the_launch_directorys_runs(tmp_path):
    out = tbexp(*TINY, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert len(list((tmp_path / "runs" / "hydra").glob("*/*/tbexp.log"))) == 1


def test_a_run_with_failed_tests_exits_3_and_keeps_them(tmp_path):
    out = tbexp(*BASE, STUCK, f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert out.returncode == 3, out.stderr
    assert "FAILED: 1 of 1 tests, by reason:" in out.stdout and "× envelope: " in out.stdout
    assert "case2/0.01deg/rep01" in out.stdout
    assert "tbexp: 1 test(s) failed" in out.stderr
    assert len(list((tmp_path / "runs" / "cache" / "tests").glob("*/*/result.json"))) == 1


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (docs/testing.md)
def test_mlflow_failing_after_the_tests_exits_4_and_keeps_the_tests(tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / "mlartifacts").write_text("a file where the artifact folder goes")  # the store opens; artifacts fail
    out = tbexp("case=case2", "repeats=1", "case.angles_deg=[3.3]", "figures.enabled=false", f"runs_dir={runs}",
                cwd=tmp_path)
    assert out.returncode == 4, out.stderr
    lines = [ln for ln in error_lines(out.stderr) if ln.startswith("tbexp:")]
    assert len(lines) == 1 and lines[0].startswith("tbexp: error: MLflow logging to sqlite:")
    assert "rerun the same command" in lines[0] and "Traceback" not in out.stderr
    assert len(list((runs / "cache" / "tests").glob("*/*/result.json"))) == 1


def test_a_config_error_found_in_the_job_is_one_line_and_exits_2(tmp_path):
    out = tbexp(*BASE, "case.angles_deg=[]", f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and "Error executing job" not in out.stderr
    lines = error_lines(out.stderr)
    assert len(lines) == 1 and lines[0].startswith("tbexp: error: ") and "case.angles_deg" in lines[0]
    assert not (tmp_path / "runs" / "cache").exists()
    (log,) = (tmp_path / "runs" / "hydra").glob("*/*/tbexp.log")
    assert "case.angles_deg" in log.read_text()  # the job log has the reason too


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (docs/testing.md)
def test_a_serial_multirun_exits_with_the_most_severe_code_of_its_jobs(tmp_path):
    out = tbexp("-m", *BASE, "case.angles_deg=[3.3],[0.01]", f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert out.returncode == 3, out.stderr
    assert sorted(o["code"] for o in outcomes(tmp_path / "runs" / "hydra" / "multirun")) == [0, 3]
    assert "tbexp: 2 jobs, 1 ok; exit 3:" in out.stderr


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (docs/testing.md)
def test_a_multirun_shows_an_overall_bar_over_its_jobs(tmp_path):
    out = tbexp("-m", *BASE, "case.angles_deg=[3.3],[4.4]", f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    bar = [part for part in out.stderr.replace("\r", "\n").splitlines() if part.startswith("tbexp jobs:")]
    assert bar and "| 0/2 " in bar[0] and "| 2/2 " in bar[-1]


def test_a_multirun_with_a_job_that_cannot_start_exits_2_and_runs_none_of_its_jobs(tmp_path):
    # the whole sweep is validated before its first test (docs/sweeps.md): no job of it runs
    out = tbexp("-m", *BASE, "case.angles_deg=[3.3],[]", "progress=false", f"runs_dir={tmp_path / 'runs'}",
                cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    codes = {next(v for v in o["overrides"] if v.startswith("case.angles_deg")): o["code"]
             for o in outcomes(tmp_path / "runs" / "hydra" / "multirun")}
    assert codes == {"case.angles_deg=[3.3]": 2, "case.angles_deg=[]": 2}
    assert not (tmp_path / "runs" / "cache" / "tests").exists() or not any((tmp_path / "runs" / "cache" / "tests").rglob("*.json"))


@pytest.mark.parametrize("launcher", [["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
                                      ["hydra/launcher=submitit_local"]], ids=["joblib", "submitit_local"])
@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (docs/testing.md)
def test_a_parallel_multirun_exit_code_counts_the_jobs_of_every_worker(launcher, tmp_path):
    out = tbexp("-m", *BASE, "case.angles_deg=[3.3],[0.01]", "progress=false", f"runs_dir={tmp_path / 'runs'}",
                *launcher, cwd=tmp_path)
    assert out.returncode == 3, out.stderr
    assert sorted(o["code"] for o in outcomes(tmp_path / "runs" / "hydra" / "multirun")) == [0, 3]


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (signals; docs/testing.md)
def test_ctrl_c_exits_130_and_keeps_the_completed_tests(tmp_path):
    # 400 tests of 600 s records: several seconds of work after the first result, so the signal
    # lands mid-run even on an idle machine (40 tests of 120 s all finished within 0.4 s of it)
    cmd = [*TBEXP, "case=case2", "repeats=400", "case.angles_deg=[3.3]", "tracking=none",
           "source.duration=600", "figures.enabled=false", f"runs_dir={tmp_path / 'runs'}"]
    proc, err = interrupt_after_first_result(cmd, tmp_path, tmp_path / "runs")
    assert proc.returncode == 130, err
    assert "tbexp: interrupted" in err and "Traceback" not in err
    assert 1 <= cached_count(tmp_path / "runs") < 400  # completed tests kept, the rest not run


@pytest.mark.parametrize("args", [["--help"], ["--cfg", "job"], ["simulate", "--help"]])
def test_informational_commands_exit_0(args, tmp_path):
    out = tbexp(*args, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
