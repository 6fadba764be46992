"""The ``tbexp`` command explains itself: help, units, one-line errors, did you mean, completion."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers import compose_cfg
from helpers import run_tbexp as tbexp
from omegaconf import OmegaConf

from tbexp import errors
from tbexp.cli import SUBCOMMANDS, main
from tbexp.cli._keys import check_keys
from tbexp.cli._report import exit_code, one_line
from tbexp.cli.app import combine_codes, job_count
from tbexp.progress import stage


def error_lines(stderr: str) -> list[str]:
    """The lines of stderr without the status lines of slow stretches (``tbexp: doing X…``)."""
    return [line for line in stderr.splitlines() if line.strip() and not line.endswith("…")]


# --- help --------------------------------------------------------------------------------------
def test_help_names_the_app_tbexp_and_lists_every_subcommand(tmp_path):
    out = tbexp("--help", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("tbexp: ")
    assert "cli is powered" not in out.stdout
    for name, (_, text) in SUBCOMMANDS.items():
        assert f"  {name:10s} {text}" in out.stdout
    assert "== Configuration groups ==" in out.stdout and "case: case1, case2, case3" in out.stdout
    assert "--shell-completion" in out.stdout and "--debug" in out.stdout
    assert "== Exit codes ==" in out.stdout and "130" in out.stdout


def test_simulate_help_gives_the_unit_of_every_argument(capsys):
    with pytest.raises(SystemExit) as ex:
        from tbexp.cli.commands.simulate import main as simulate_main

        simulate_main(["--help"])
    assert ex.value.code == 0
    text = capsys.readouterr().out
    assert "release angle θ0 (deg)" in text and "record length (s" in text and "sampling rate (Hz" in text


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_subcommand_answers_help_through_the_tbexp_command(name, capsys):
    assert main([name, "--help"]) == 0
    assert "usage:" in capsys.readouterr().out


def test_simulate_prints_each_metric_with_its_unit(capsys):
    import tbexp as tb

    assert main(["simulate", "case2", "11.2", "--duration", "60"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "case2, θ0 = 11.2 deg, 60 s at 240 Hz"
    printed = {ln.split()[0]: ln.split()[1:] for ln in lines[1:]}
    expected = tb.analyze(tb.simulate("case2", 11.2, duration=60.0))
    assert set(printed) == set(expected)
    assert printed["bandwidth"][1] == "rad/s" and printed["storage_time"][1] == "s"
    assert printed["tb_product_normalized"][1] == "1"
    for k, v in expected.items():
        assert float(printed[k][0]) == pytest.approx(v, rel=1e-5, abs=1e-12)


# --- one-line errors with a "did you mean" -----------------------------------------------------
def test_simulate_unknown_case_is_one_line_naming_the_nearest_case_and_exits_2(tmp_path):
    out = tbexp("simulate", "case4", "11.2", cwd=tmp_path)
    assert out.returncode == 2
    assert error_lines(out.stderr) == [
        "tbexp: error: case 'case4': no such case (did you mean case3?); known: case1, case2, case3, "
        "case3_gaussian, case3_hill_in_front, case3_inverse_cube, case3_magpylib"
    ]


def test_debug_flag_keeps_the_traceback(tmp_path):
    out = tbexp("--debug", "simulate", "case4", "11.2", cwd=tmp_path)
    assert out.returncode == 2
    assert "Traceback (most recent call last)" in out.stderr and "ConfigError" in out.stderr


def test_hydra_full_error_keeps_the_traceback(tmp_path):
    out = tbexp("case=case4", cwd=tmp_path, env={"HYDRA_FULL_ERROR": "1"})
    assert out.returncode == 2
    assert "Traceback (most recent call last)" in out.stderr and "MissingConfigException" in out.stderr


def test_an_unknown_case_option_is_one_line_naming_the_nearest_and_exits_2(tmp_path):
    out = tbexp("case=case4", cwd=tmp_path)
    assert out.returncode == 2
    lines = error_lines(out.stderr)
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert lines[0].startswith("tbexp: error: case=case4: no config 'case4' in group 'case' (did you mean case3?)")
    assert "available: case1, case2, case3," in lines[0] and "_base" not in lines[0]  # not the internal base
    assert not (tmp_path / "runs").exists()  # nothing ran


def test_a_misspelt_key_names_the_nearest_valid_key_instead_of_suggesting_plus(tmp_path):
    out = tbexp("case.barrier.restitutoin=0.5", cwd=tmp_path)
    assert out.returncode == 2
    assert error_lines(out.stderr) == [
        "tbexp: error: case.barrier.restitutoin: unknown config key (did you mean case.barrier.restitution?)"
    ]


def test_plus_on_a_misspelt_key_is_an_error_naming_the_nearest_valid_key(tmp_path):
    out = tbexp("+case.barrier.restitutoin=0.5", "case=case2", "repeats=1", "case.angles_deg=[3.3]",
                "tracking=none", f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert error_lines(out.stderr) == [
        "tbexp: error: case.barrier.restitutoin: unknown config key (did you mean case.barrier.restitution?)"
    ]
    assert not (tmp_path / "runs" / "cache").exists()  # no test ran


def test_a_new_key_in_a_free_form_mapping_points_to_plus(tmp_path):
    out = tbexp("source.options.render.x=1", cwd=tmp_path)
    assert out.returncode == 2
    assert error_lines(out.stderr) == [
        "tbexp: error: source.options.render.x: not in the config (source.options.render is a free-form mapping); "
        "To append to your config use +source.options.render.x=1"
    ]


def test_a_wrong_type_is_one_line_naming_the_key(tmp_path):
    out = tbexp("source.duration=abc", cwd=tmp_path)
    assert out.returncode == 2
    assert error_lines(out.stderr) == [
        "tbexp: error: source.duration: Value 'abc' of type 'str' could not be converted to Float"
    ]


def test_check_keys_reports_every_key_outside_the_schema_with_its_full_path():
    cfg = compose_cfg(["+case.barrier.restitutoin=0.5", "+source.durration=3", "+colour=red"])
    with pytest.raises(errors.ConfigError) as ex:
        check_keys(cfg)
    assert str(ex.value).split("; ") == [
        "case.barrier.restitutoin: unknown config key (did you mean case.barrier.restitution?)",
        "source.durration: unknown config key (did you mean source.duration?)",
        "colour: unknown config key",
    ]


@pytest.mark.parametrize("overrides", [
    [], ["case=case1"], ["case=case3"], ["case=case3_gaussian"], ["case=case3_inverse_cube"],
    ["case=case3_hill_in_front"], ["analyzers=full", "+analyzers.params.envelope.extra_key=1"],
    ["source=csv"], ["source=video"], ["tracking=none"], ["+experiment=design"], ["+experiment=design_small"],
])
def test_every_shipped_config_passes_the_key_check(overrides):
    check_keys(compose_cfg(overrides))


# --- exit codes ----------------------------------------------------------------------------------
@pytest.mark.parametrize("exc, code", [
    (errors.ConfigError("repeats: must be at least 1"), 2),
    (errors.SourceError("bad.mp4: truncated"), 2),
    (errors.StoreError("runs/cache: read-only"), 2),
    (errors.AnalyzerError("unknown analyzer"), 2),
    (errors.MLflowError("MLflow logging failed"), 4),
    (KeyboardInterrupt(), 130),
    (RuntimeError("a bug"), 1),
    (ValueError("a bug outside validation"), 1),
])
def test_each_error_class_maps_to_its_exit_code(exc, code):
    assert exit_code(exc) == code


def test_a_value_error_raised_while_preparing_the_job_is_a_start_error():
    with pytest.raises(ValueError) as ex, stage("prepare", "validating", enabled=False):
        raise ValueError("case.angles_deg: empty angle grid")
    assert exit_code(ex.value) == 2
    assert one_line(ex.value) == "case.angles_deg: empty angle grid"


def test_the_multirun_exit_code_is_the_most_severe_of_its_jobs():
    assert combine_codes([0, 0]) == 0
    assert combine_codes([0, 3, 0]) == 3
    assert combine_codes([3, 4]) == 4
    assert combine_codes([4, 2, 3]) == 2
    assert combine_codes([2, 1]) == 1
    assert combine_codes([1, 130, 0]) == 130
    assert combine_codes([]) == 0


def test_the_error_classes_share_the_tbexp_root_and_keep_value_error_where_specified():
    for cls in (errors.ConfigError, errors.SourceError, errors.AnalyzerError, errors.MLflowError,
                errors.StoreError):
        assert issubclass(cls, errors.TbexpError)
    assert issubclass(errors.ConfigError, ValueError) and issubclass(errors.SourceError, ValueError)
    assert sorted(errors.__all__) == sorted(["TbexpError", "ConfigError", "SourceError", "AnalyzerError",
                                             "MLflowError", "StoreError"])


def test_each_error_name_is_one_class_and_the_old_names_warn():
    import tbexp.analyzers
    import tbexp.sources
    import tbexp.sources.errors

    assert tbexp.sources.SourceError is errors.SourceError is tbexp.sources.errors.SourceError
    assert tbexp.analyzers.AnalyzerError is errors.AnalyzerError
    assert issubclass(tbexp.sources.TrackLostError, errors.SourceError)
    assert not issubclass(tbexp.sources.TrackLostError, errors.MLflowError)
    with pytest.warns(DeprecationWarning, match=r"tbexp\.errors\.TrackingError is deprecated: use tbexp\.errors\.MLflowError"):
        assert errors.TrackingError is errors.MLflowError
    for module in (tbexp.sources, tbexp.sources.errors):
        with pytest.warns(DeprecationWarning, match=r"TrackingError is deprecated: use .*TrackLostError"):
            assert module.TrackingError is tbexp.sources.TrackLostError


# --- completion, progress, job count -----------------------------------------------------------
def test_tab_completion_offers_the_subcommands_and_hydra_overrides(tmp_path):
    out = tbexp("-sc", "query=bash", cwd=tmp_path, env={"COMP_LINE": "tbexp si"})
    assert out.returncode == 0 and out.stdout.split() == ["simulate"]
    out = tbexp("-sc", "query=bash", cwd=tmp_path, env={"COMP_LINE": "tbexp "})
    words = out.stdout.split()
    assert words[:len(SUBCOMMANDS)] == list(SUBCOMMANDS)
    assert "case=" in words and "repeats=" in words
    out = tbexp("-sc", "query=bash", cwd=tmp_path, env={"COMP_LINE": "tbexp case=case2 rep"})
    assert out.stdout.split() == ["repeats="]


def test_the_completion_script_installs_for_the_tbexp_command(tmp_path):
    out = tbexp("-sc", "install=bash", cwd=tmp_path)
    assert out.returncode == 0
    assert "hydra_bash_completion" in out.stdout and "-sc query=bash" in out.stdout


def test_a_long_stage_says_what_it_is_doing(capsys):
    with stage("logging", "logging case2 to MLflow", after=0.0):
        for _ in range(6000):  # poll: the status thread prints once, off a terminal
            if "logging case2 to MLflow" in capsys.readouterr().err:
                break
            import time

            time.sleep(0.01)
        else:
            pytest.fail("no status line")


def test_job_count_multiplies_the_sweeps_of_the_command_line_and_the_sweeper_params():
    cfg = OmegaConf.create({"hydra": {
        "sweeper": {"_target_": "hydra._internal.core_plugins.basic_sweeper.BasicSweeper",
                    "params": {"seed": "0,1", "case.barrier.restitution": "0.4,0.6,0.8"}},
        "overrides": {"task": ["case=case1,case2", "repeats=1", "case.barrier.restitution=0.5,0.7",
                               "workers=range(1,4)"]},
    }})
    assert job_count(cfg) == 2 * 2 * 2 * 3  # seed x case x restitution (command line wins) x workers


def test_outcome_files_are_json_with_the_exit_code(tmp_path):
    out = tbexp("case=case2", "repeats=1", "case.angles_deg=[3.3]", "tracking=none", "figures.enabled=false",
                "progress=false", f"runs_dir={tmp_path / 'runs'}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    (f,) = (tmp_path / "runs" / "hydra").glob("*/*/tbexp_outcome.json")
    o = json.loads(f.read_text())
    assert o["code"] == 0 and o["failed"] == 0 and o["error"] is None


def test_the_dispatch_is_lazy_nothing_heavy_is_imported_before_a_subcommand_runs(tmp_path):
    code = ("import sys, tbexp.cli; heavy = [m for m in ('hydra', 'mlflow', 'matplotlib', 'cv2', 'tbexp.paper', "
            "'tbexp.sources.video', 'tbexp.identify') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
