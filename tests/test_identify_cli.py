"""The identification command line: a simulated record, the case YAML and the MLflow run."""

from __future__ import annotations

import math

import pytest
import yaml

from tbexp.cli.commands.identify import main
from tbexp.model import PendulumModel


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ident_cli")
    uri = f"sqlite:///{tmp}/mlflow.db"
    out = tmp / "conf" / "case" / "mycase.yaml"
    rc = main(
        [
            "identify", "--simulate", "case1:6", "--duration", "60", "--validate", "case1:15",
            "--out-case", str(out), "--tracking-uri", uri,
        ]
    )
    return rc, uri, out


def test_cli_exit_code_zero(cli_run):
    assert cli_run[0] == 0


def test_cli_writes_case_yaml_the_model_loads(cli_run):
    model = PendulumModel.from_config(yaml.safe_load(cli_run[2].read_text()))
    assert model.name == "mycase"
    assert abs(model.omega0 / 2.8247 - 1) < 5e-4


def test_cli_logs_parameters_uncertainties_r2_and_figures(cli_run):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=cli_run[1])
    exp = client.get_experiment_by_name("identification")
    (run,) = client.search_runs([exp.experiment_id])
    m = run.data.metrics
    for key in ("omega0", "omega0_std", "viscous_std", "friction_std", "corr_viscous_friction", "r2", "validation_r2"):
        assert key in m and math.isfinite(m[key]), key
    assert m["validation_r2"] >= 0.99
    arts = {a.path for a in client.list_artifacts(run.info.run_id, "figures")}
    assert {"figures/fit.png", "figures/validation.png"} <= arts


def test_bad_simulate_spec_is_one_line_and_exit_code_2(capsys):
    assert main(["identify", "--simulate", "case1-6", "--no-mlflow"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tbexp identify: --simulate expects CASE:ANGLE_DEG") and "\n" not in err


def test_two_sources_at_once_is_a_usage_error(capsys):
    assert main(["identify", "--simulate", "case1:6", "--csv", "x.csv", "--no-mlflow"]) == 2
    assert "exactly one of" in capsys.readouterr().err
