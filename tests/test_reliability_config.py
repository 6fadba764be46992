"""Validation up front: every bad value is one line naming its key, before any test or MLflow call."""


import pytest
from helpers import SMALL, compose_cfg, run_tbexp

from tbexp.errors import ConfigError
from tbexp.experiment.config.validate import validate_config
from tbexp.experiment.jobs.job import run_job, summary_text
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import prepare

FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false"]


def _problem(overrides, tmp_path) -> str:
    with pytest.raises(ConfigError) as err:
        prepare(compose_cfg(["case=case2", *overrides], runs_dir=tmp_path / "runs"))
    return str(err.value)


@pytest.mark.parametrize("override, key, shown", [
    ("source.duration=-1", "source.duration", "-1"),
    ("source.rate=0", "source.rate", "0"),
    ("source.duration=nan", "source.duration", "nan"),
    ("source.settle=-1", "source.settle", "-1"),
    ("source.noise.angle_deg=-0.1", "source.noise.angle_deg", "-0.1"),
    ("source.cutoff=0", "source.cutoff", "0"),
    ("source.order=0", "source.order", "0"),
    ("repeats=0", "repeats", "0"),
    ("workers=0", "workers", "0"),
    ("timeout=-5", "timeout", "-5"),
    ("figures.dpi=0", "figures.dpi", "0"),
    ("tracking.batch_size=5000", "tracking.batch_size", "5000"),
])
def test_a_bad_source_or_job_parameter_is_one_line_naming_key_value_and_range(override, key, shown, tmp_path):
    msg = _problem([override], tmp_path)
    assert "\n" not in msg
    assert msg.startswith(f"{key} = ") and shown in msg.split(":")[0]
    assert "must be" in msg  # the allowed range follows
    assert not list((tmp_path / "runs").glob("cache/tests/*/*/result.json"))
    assert not (tmp_path / "runs" / "mlflow.db").exists()  # no MLflow call either


def test_the_range_is_stated_with_its_unit(tmp_path):
    assert _problem(["source.duration=-1"], tmp_path) == "source.duration = -1.0 s: must be a finite number > 0 s and ≤ 1e+06 s"
    assert "Hz" in _problem(["source.rate=0"], tmp_path)


def test_a_cutoff_above_the_nyquist_frequency_is_rejected(tmp_path):
    msg = _problem(["source.rate=15"], tmp_path)
    assert "source.cutoff = 10 Hz" in msg and "Nyquist" in msg and "7.5 Hz" in msg


def test_angle_zero_is_rejected_with_the_reason_before_the_curve_grid(tmp_path):
    msg = _problem(["case.angles_deg=[0,3.3]"], tmp_path)
    assert msg.startswith("case.angles_deg.0 = 0.0°") and "no T-B product" in msg
    assert "Geometric" not in msg


def test_angles_on_both_sides_are_rejected(tmp_path):
    assert "one side" in _problem(["case.angles_deg=[-3.3,3.3]"], tmp_path)


def test_every_problem_is_reported_at_once_one_line_each(tmp_path):
    msg = _problem(["source.duration=-1", "source.rate=0", "repeats=0"], tmp_path)
    lines = msg.splitlines()
    assert [ln.split(" = ")[0] for ln in lines] == ["repeats", "source.duration", "source.rate"]


def test_a_misspelt_key_gets_a_did_you_mean():
    cfg = {"case": {"name": "c", "omega0": 4.0, "viscous": 0.01, "friction": 0.0, "length": 0.5, "angles_deg": [3.0]},
           "source": {"name": "simulated", "duratoin": 10.0}, "analyzers": {"run": ["envelope"]}, "repeats": 2}
    with pytest.raises(ConfigError, match=r"source\.duratoin: unknown key \(did you mean 'duration'\?\)"):
        validate_config(cfg)


def test_a_misspelt_analyzer_or_source_name_gets_a_did_you_mean(tmp_path):
    assert "did you mean 'bandwidth'" in _problem(["analyzers.run=[envelope,bandwith]"], tmp_path)
    assert "did you mean 'envelope'" in _problem(["+analyzers.params.envelop.min_height=0.1"], tmp_path)
    assert "did you mean 'simulated'" in _problem(["source.name=simulatd"], tmp_path)


def test_a_bad_case_parameter_names_its_key(tmp_path):
    assert _problem(["case.omega0=-4"], tmp_path).startswith("case.omega0 = -4.0 rad/s: must be")
    assert _problem(["case.barrier.restitution=1.5"], tmp_path).startswith("case.barrier.restitution = 1.5:")


def test_a_measured_source_without_its_folder_is_rejected_naming_the_key(tmp_path):
    assert "source.root = " in _problem(["source=video", f"source.root={tmp_path / 'nowhere'}"], tmp_path)
    assert "no such folder" in _problem(["source=csv", f"source.root={tmp_path / 'nowhere'}"], tmp_path)


def test_the_command_line_rejects_a_bad_source_before_running_any_test(tmp_path):
    """The issue's repro: `tbexp case=case2 source.duration=-1` ran all 80 tests, then logged 80 failed runs."""
    out = run_tbexp("case=case2", "source.duration=-1", "progress=false", f"runs_dir={tmp_path / 'runs'}",
                    f"hydra.run.dir={tmp_path / 'h'}", cwd=tmp_path)
    assert out.returncode != 0
    assert "source.duration = -1.0 s: must be a finite number > 0 s" in out.stderr
    assert not list((tmp_path / "runs").glob("cache/tests/*/*/result.json"))
    assert not (tmp_path / "runs" / "mlflow.db").exists()


def test_a_multirun_with_one_bad_job_runs_none_of_its_jobs(tmp_path):
    out = run_tbexp("-m", "case=case2", "source.duration=40,-1", "repeats=1", "progress=false",
                    f"runs_dir={tmp_path / 'runs'}", f"hydra.sweep.dir={tmp_path / 'sw'}", cwd=tmp_path)
    assert out.returncode != 0
    assert "job 1 (case=case2 source.duration=-1" in out.stderr and "source.duration = -1.0 s" in out.stderr
    assert not list((tmp_path / "runs").glob("cache/tests/*/*/result.json"))  # job 0, valid, did not run either
    assert not (tmp_path / "runs" / "mlflow.db").exists()


def test_a_job_with_failed_tests_reports_them_grouped_by_reason(tmp_path):
    # 2 s records: too short for three envelope maxima at 1.5 deg, so every test fails the same way
    cfg = compose_cfg(FAST + ["case=case1", "case.angles_deg=[1.5,2.0]", "source.duration=2"], runs_dir=tmp_path)
    out = run_job(cfg)
    assert out["tests"] == 4 and out["failed"] == 4
    ((reason, n, first),) = out["failures"]
    assert reason.startswith("envelope: ") and n == 4 and first == ["case1/1.5deg/rep01", "case1/1.5deg/rep02",
                                                                     "case1/2deg/rep01"]
    text = summary_text(run_study(cfg))
    assert "FAILED: 4 of 4 tests, by reason:" in text and "4 × envelope: " in text


def test_a_job_where_every_test_succeeds_reports_no_failure(tmp_path):
    out = run_job(compose_cfg(FAST + ["case=case2", "case.angles_deg=[8.6]"], runs_dir=tmp_path))
    assert out["tests"] == 2 and out["failed"] == 0 and out["failures"] == []
