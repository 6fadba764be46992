"""The cluster settings that need no cluster: SLURM tags, database URIs, the Optuna storage."""

from __future__ import annotations

import pytest

from tbexp.experiment.jobs.scheduler import batch_job_tags, slurm_job_id, submitit_folder
from tbexp.tracking._mlflow import is_database_uri, masked

pytestmark = pytest.mark.integration


def test_a_task_of_a_job_array_is_named_as_squeue_shows_it():
    env = {"SLURM_JOB_ID": "1240", "SLURM_ARRAY_JOB_ID": "1237", "SLURM_ARRAY_TASK_ID": "3",
           "SLURMD_NODENAME": "node7", "SLURM_JOB_PARTITION": "short"}
    assert slurm_job_id(env) == "1237_3"
    tags = batch_job_tags(env)
    assert tags == {"slurm.job_id": "1237_3", "slurm.raw_job_id": "1240", "slurm.node": "node7",
                    "slurm.partition": "short"}


def test_a_plain_slurm_job_keeps_its_id_and_outside_slurm_there_are_no_tags():
    assert slurm_job_id({"SLURM_JOB_ID": "99"}) == "99"
    assert batch_job_tags({"SUBMITIT_FOLDER": "/x", "SUBMITIT_EXECUTOR": "local"}) == {}


def test_database_uris_are_told_from_files_and_servers():
    assert is_database_uri("postgresql+psycopg2://u@h:5432/db") and is_database_uri("postgresql://h/db")
    assert is_database_uri("mysql+pymysql://u:p@h/db")
    assert not is_database_uri("sqlite:////tmp/mlflow.db") and not is_database_uri("http://127.0.0.1:5000")


def test_a_password_in_a_store_uri_is_masked():
    assert masked("postgresql+psycopg2://mlflow:s3cret@db.example:5432/mlflow") == \
        "postgresql+psycopg2://mlflow:***@db.example:5432/mlflow"
    assert masked("postgresql://mlflow@db/mlflow") == "postgresql://mlflow@db/mlflow"
    assert masked("http://127.0.0.1:5000") == "http://127.0.0.1:5000"


def test_the_submitit_folder_is_the_configured_one_up_to_its_job_id(tmp_path):
    assert submitit_folder(f"{tmp_path}/sweep/.submitit/%j", tmp_path / "sweep") == tmp_path / "sweep" / ".submitit"
    assert submitit_folder(None, tmp_path / "sweep") == tmp_path / "sweep" / ".submitit"


def test_the_optuna_storage_comes_from_the_environment_unless_configured(tmp_path, monkeypatch):
    from tbexp.design.sweeper import OptunaSweeperImpl

    monkeypatch.setenv("TBEXP_OPTUNA_STORAGE", "postgresql+psycopg2://o@db/optuna")
    assert OptunaSweeperImpl()._storage_url() == "postgresql+psycopg2://o@db/optuna"
    assert OptunaSweeperImpl(storage=f"sqlite:///{tmp_path}/o.db")._storage_url() == f"sqlite:///{tmp_path}/o.db"


def _first_design(sampler) -> float:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(sampler=sampler)  # in memory
    return study.ask({"x": optuna.distributions.FloatDistribution(0.0, 1.0)}).params["x"]


def test_workers_of_a_job_array_draw_their_own_start_up_designs(monkeypatch):
    from tbexp.design.sweeper import OptunaSweeperImpl

    sw = OptunaSweeperImpl(sampler={"_target_": "optuna.samplers.TPESampler", "seed": 5})
    monkeypatch.delenv("SLURM_ARRAY_TASK_ID", raising=False)
    lone = _first_design(sw._sampler(0))
    assert _first_design(sw._sampler(0)) == lone  # seeded: the same design again
    monkeypatch.setenv("SLURM_ARRAY_TASK_ID", "0")
    assert _first_design(sw._sampler(0)) == lone  # task 0 draws a lone worker's designs
    monkeypatch.setenv("SLURM_ARRAY_TASK_ID", "1")
    assert _first_design(sw._sampler(0)) != lone


def test_a_cancelled_slurm_job_ends_the_sweep_as_interrupted_in_one_line_naming_its_log():
    import io

    from submitit.core.utils import UncompletedJobError

    from tbexp.cli._report import report

    # the message submitit 1.5 raises when a job leaves the queue without a result
    exc = UncompletedJobError("Job 4_0 (task: 0) with path /s/.submitit/4_0/4_0_0_result.pkl\n"
                              "has not produced any output (state: CANCELLED by 0)\nError stream produced:\n"
                              "----\nTraceback (most recent call last):\n  File ...\nKeyboardInterrupt")
    out = io.StringIO()
    assert report(exc, debug=False, stream=out) == 130
    (line,) = out.getvalue().splitlines()
    assert line == ("tbexp: interrupted: job 4_0 ended without a result (state: CANCELLED by 0); its log: "
                    "/s/.submitit/4_0/4_0_0_log.err; completed tests are kept (rerun the same command to resume)")
    oom = UncompletedJobError("Job 7 (task: 0) with path /s/7/7_0_result.pkl\nhas not produced any output "
                              "(state: OUT_OF_MEMORY)")
    out = io.StringIO()
    assert report(oom, debug=False, stream=out) == 1 and out.getvalue().startswith("tbexp: error: job 7 ended")
