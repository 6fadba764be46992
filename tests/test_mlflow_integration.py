"""MLflow for real: a local SQLite store, a real `mlflow server` on 127.0.0.1, parallel jobs."""

import os
import subprocess

import pytest
from conftest import free_port as _free_port
from conftest import start_mlflow_server
from helpers import TBEXP, run_tbexp
from mlflow.tracking import MlflowClient

pytestmark = pytest.mark.integration

SMALL = ["repeats=2", "source.duration=40", "figures.curve_points=3", "progress=false"]


def _tbexp(args, tmp_path, env_extra=None, timeout=600):
    return run_tbexp(*args, cwd=tmp_path, env=env_extra, timeout=timeout, check=True)


@pytest.fixture(scope="module")
def mlflow_server(tmp_path_factory):
    with start_mlflow_server(tmp_path_factory.mktemp("mlflow-server")) as (url, _):
        yield url


def _runs(client, exp_name, kind):
    exp = client.get_experiment_by_name(exp_name)
    return client.search_runs([exp.experiment_id], filter_string=f"tags.`tbexp.kind` = '{kind}'", max_results=1000)


def test_a_sweep_logs_over_http_to_a_real_tracking_server(mlflow_server, tmp_path):
    _tbexp(["case=case2", "case.angles_deg=[1.0,8.6]", *SMALL, "figures.per_angle=true", f"runs_dir={tmp_path / 'runs'}",
            "tracking.experiment=http-test", f"hydra.run.dir={tmp_path / 'h'}"],
           tmp_path, {"MLFLOW_TRACKING_URI": mlflow_server})
    client = MlflowClient(tracking_uri=mlflow_server)
    (case_run,) = _runs(client, "http-test", "case")
    assert case_run.data.tags["case"] == "case2"
    assert case_run.data.params["case.barrier.restitution"] == "0.6"
    angles = _runs(client, "http-test", "angle")
    assert sorted(r.data.tags["theta0_deg"] for r in angles) == ["1", "8.6"]
    for r in angles:
        for m in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy"):
            assert r.data.metrics[f"{m}_n"] == 2
            assert f"{m}_mean" in r.data.metrics and f"{m}_std" in r.data.metrics
    assert len(_runs(client, "http-test", "test")) == 4
    arts = {a.path for a in client.list_artifacts(case_run.info.run_id)}
    assert {"config.yaml", "angles.csv", "tests.csv", "curve.csv", "fig4_case2.png"} <= arts
    (a86,) = [r for r in angles if r.data.tags["theta0_deg"] == "8.6"]
    arts = {a.path for a in client.list_artifacts(a86.info.run_id)}
    assert "tests.csv" in arts and any(p.endswith(".png") for p in arts)


def test_a_multirun_against_an_unreachable_server_fails_before_any_work(tmp_path):
    port = _free_port()
    env = dict(os.environ, MLFLOW_TRACKING_URI=f"http://127.0.0.1:{port}")
    cmd = [*TBEXP, "case=case2", *SMALL, f"runs_dir={tmp_path / 'runs'}",
           f"hydra.run.dir={tmp_path / 'h'}"]
    out = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode != 0
    assert f"127.0.0.1:{port}" in out.stderr and "unreachable" in out.stderr
    assert not list((tmp_path / "runs" / "cache").glob("tests/*/*/result.json"))  # no test ran


def test_parallel_jobs_share_one_sqlite_store_without_locking(tmp_path):
    runs = tmp_path / "runs"
    out = _tbexp(["-m", "case=case1,case2", "case.angles_deg=[3.3,8.6]", *SMALL, f"runs_dir={runs}",
                  "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "tracking.experiment=parallel-test",
                  f"hydra.sweep.dir={tmp_path / 'sweep'}"], tmp_path)
    assert "locked" not in out.stderr.lower()
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    cases = _runs(client, "parallel-test", "case")
    assert sorted(r.data.tags["case"] for r in cases) == ["case1", "case2"]
    assert len(_runs(client, "parallel-test", "angle")) == 4
    assert len(_runs(client, "parallel-test", "test")) == 8
    (sweep,) = _runs(client, "parallel-test", "sweep")
    assert all(r.data.tags["mlflow.parentRunId"] == sweep.info.run_id for r in cases)
    arts = {a.path for a in client.list_artifacts(sweep.info.run_id)}
    assert {"fig4_comparison.png", "comparison.csv"} <= arts
    assert sweep.info.status == "FINISHED"


