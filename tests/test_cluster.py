"""The cluster tier: the paper's study as SLURM jobs, logged to a tracking server on PostgreSQL.

Real services, all on 127.0.0.1 and started here (``tests/cluster_services.py``): a one-node
SLURM cluster (Debian's slurm-wlm 22.05 with munge and slurmdbd, ``tools/slurm-local.sh``), a
PostgreSQL 15 cluster of its own (initdb in a temporary directory, run as ``postgres``) and
``mlflow server`` with that database as its backend store. Skipped, with the reason, where they
cannot run (not root, packages missing and not installable). Nothing is left running: the
services fixture checks the daemons' PIDs and the process table after its teardown.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from cluster_services import (
    cluster_unavailable,
    create_database,
    mlflow_server_on,
    postgres_pid,
    postgres_server,
    slurm_cluster,
    slurm_daemons_alive,
    wait_for,
)
from conftest import READY_BUDGET, alive
from helpers import TBEXP, run_tbexp
from mlflow.tracking import MlflowClient

pytestmark = [pytest.mark.integration, pytest.mark.cluster]

SMALL = ["repeats=2", "source.duration=40", "figures.curve_points=3", "progress=false", "case.angles_deg=[3.3,8.6]"]
STUDY = ["-m", "case=case1,case2,case3", *SMALL]
SLURM = ["hydra/launcher=submitit_slurm", "hydra.launcher.partition=debug", "hydra.launcher.timeout_min=30"]
#: params that name where a run was stored, not what it computed
WHERE = ("runs_dir", "tracking.")

_STARTED: dict[str, object] = {}  # what this module started, for the final check


@pytest.fixture(scope="module")
def services(tmp_path_factory):
    reason = cluster_unavailable()
    if reason:
        pytest.skip(reason)
    d = tmp_path_factory.mktemp("cluster")
    with slurm_cluster(d / "slurm") as slurm_env, postgres_server() as (pg_uri, pg_data):
        _STARTED.update(slurm_dir=d / "slurm", pg_data=pg_data, pg_pid=postgres_pid(pg_data))
        with mlflow_server_on(pg_uri, d / "mlflow") as (url, proc):
            _STARTED["mlflow_pid"] = proc.pid
            yield {"slurm_env": slurm_env, "pg_uri": pg_uri, "url": url, "dir": d}
    # torn down: nothing this tier started runs any more (daemons by PID, jobs by the process table)
    left = [f"{name} still runs" for name in slurm_daemons_alive(d / "slurm")]
    left += [f"{k} {_STARTED[k]} still runs" for k in ("pg_pid", "mlflow_pid") if _STARTED[k] and alive(int(_STARTED[k]))]
    roots = (str(d), str(pg_data), str(tmp_path_factory.getbasetemp()))
    ps = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True, check=True).stdout
    left += [ln.strip() for ln in ps.splitlines() if any(r in ln for r in roots)]
    assert not left, left


def _env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(extra or {})
    return env


def _tbexp(args, cwd: Path, env_extra: dict | None = None, timeout: float = 1800) -> subprocess.CompletedProcess:
    out = run_tbexp(*args, cwd=cwd, env=env_extra, timeout=timeout)
    (cwd / f"tbexp-{time.monotonic_ns()}.log").write_text(out.stdout + "\n--- stderr ---\n" + out.stderr)
    return out


def _ok(out: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert out.returncode == 0, (out.stdout[-2000:], out.stderr[-4000:])
    return out


def _runs(client: MlflowClient, experiment: str, kind: str | None = None, view=None):
    from mlflow.entities import ViewType

    exp = client.get_experiment_by_name(experiment)
    flt = f"tags.`tbexp.kind` = '{kind}'" if kind else ""
    return client.search_runs([exp.experiment_id], filter_string=flt, max_results=5000,
                              run_view_type=view or ViewType.ACTIVE_ONLY)


def _results(client: MlflowClient, experiment: str) -> dict:
    """What the study computed, keyed by what it is (not by run ids or times)."""
    out = {}
    for r in _runs(client, experiment, "test"):
        t = r.data.tags
        out[("test", t["case"], t["theta0_deg"], t["repeat"])] = (r.data.metrics, t["tbexp.test_key"], r.info.status)
    for r in _runs(client, experiment, "angle"):
        out[("angle", r.data.tags["case"], r.data.tags["theta0_deg"])] = (r.data.metrics, r.info.status)
    for r in _runs(client, experiment, "series"):
        out[("series", r.data.tags["case"], r.data.tags["repeat"])] = (r.data.metrics, r.info.status)
    for r in _runs(client, experiment, "case"):
        params = {k: v for k, v in r.data.params.items() if not k.startswith(WHERE)}
        hist = [(m.step, m.value) for m in client.get_metric_history(r.info.run_id, "fig4/tb_product")]
        out[("case", r.data.tags["case"])] = (r.data.metrics, params, sorted(hist), r.data.tags["tbexp.job_key"],
                                             r.info.status)
    return out


@pytest.fixture(scope="module")
def local_study(tmp_path_factory):
    """The same study run locally (basic launcher, SQLite store): the reference."""
    d = tmp_path_factory.mktemp("local")
    _ok(_tbexp([*STUDY, f"runs_dir={d / 'runs'}", "tracking.experiment=study", f"hydra.sweep.dir={d / 'sweep'}"], d))
    client = MlflowClient(tracking_uri=f"sqlite:///{d / 'runs' / 'mlflow.db'}")
    return _results(client, "study")


def test_the_study_as_slurm_jobs_on_the_postgresql_server_matches_a_local_run_to_the_last_bit(services, local_study,
                                                                                              tmp_path):
    _ok(_tbexp([*STUDY, *SLURM, f"runs_dir={tmp_path / 'runs'}", "tracking.experiment=slurm-study",
                f"hydra.sweep.dir={tmp_path / 'sweep'}"], tmp_path,
               {**services["slurm_env"], "MLFLOW_TRACKING_URI": services["url"]}))
    client = MlflowClient(tracking_uri=services["url"])
    got = _results(client, "slurm-study")
    assert len([k for k in got if k[0] == "test"]) == 3 * 2 * 2
    assert got.keys() == local_study.keys()
    for k in local_study:
        assert got[k] == local_study[k], k  # floats compared exactly
    # each case run names the SLURM job that computed it and its log, which exists
    cases = _runs(client, "slurm-study", "case")
    job_ids = {r.data.tags["slurm.job_id"] for r in cases}
    assert len(job_ids) == 3 and all("_" in j for j in job_ids)  # three tasks of one job array
    assert len({j.split("_")[0] for j in job_ids}) == 1
    for r in cases:
        log = Path(r.data.tags["slurm.log"])
        assert log.is_file() and log.parent.parent == tmp_path / "sweep" / ".submitit"
        assert r.data.tags["slurm.job_id"] in log.name
    sacct = subprocess.run(["sacct", "-n", "-P", "-X", "-o", "JobID,State", "-j", next(iter(job_ids)).split("_")[0]],
                           env=_env(services["slurm_env"]), capture_output=True, text=True, check=True).stdout
    states = dict(line.split("|") for line in sacct.split())
    assert {states[j] for j in job_ids} == {"COMPLETED"}
    (sweep,) = _runs(client, "slurm-study", "sweep")
    assert sweep.info.status == "FINISHED"
    arts = {a.path for a in client.list_artifacts(sweep.info.run_id)}
    assert {"fig4_comparison.png", "comparison.csv"} <= arts


def test_a_job_logs_straight_to_postgresql_in_one_transaction_like_a_local_run(services, local_study, tmp_path):
    uri = create_database(services["pg_uri"], "direct")
    out = _ok(_tbexp([*STUDY, f"runs_dir={tmp_path / 'runs'}", "tracking.experiment=study",
                      f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path / 'sweep'}"], tmp_path))
    assert "psycopg2" not in out.stderr
    got = _results(MlflowClient(tracking_uri=uri), "study")
    assert got == local_study
    # the artifacts go to runs_dir (the shared filesystem), not to ./mlruns of the working directory
    assert (tmp_path / "runs" / "mlartifacts" / "study").is_dir() and not (tmp_path / "mlruns").exists()


def test_an_unreachable_postgresql_store_is_one_line_naming_it_before_any_test(tmp_path):
    from conftest import free_port

    uri = f"postgresql+psycopg2://tbexp:secret@127.0.0.1:{free_port()}/mlflow"
    out = _tbexp(["case=case2", *SMALL, f"runs_dir={tmp_path / 'runs'}", f"tracking.uri={uri}",
                  f"hydra.run.dir={tmp_path / 'h'}"], tmp_path, timeout=600)
    assert out.returncode == 2
    line = [ln for ln in out.stderr.splitlines() if "unreachable" in ln]
    assert line and "tbexp:***@127.0.0.1" in line[0] and "secret" not in out.stderr
    assert "Traceback" not in out.stderr
    assert not list((tmp_path / "runs").glob("cache/tests/*/*/result.json"))


def _squeue(env: dict) -> list[tuple[str, str]]:
    out = subprocess.run(["squeue", "-h", "-o", "%i|%T"], env=env, capture_output=True, text=True).stdout
    return [tuple(line.split("|")) for line in out.split()]


def test_a_cancelled_slurm_job_then_the_same_command_logs_every_test_once_and_none_running(services, tmp_path):
    env = {**services["slurm_env"], "MLFLOW_TRACKING_URI": services["url"]}
    # bigger jobs than SMALL, so that one is cancelled in the middle of its tests
    args = ["-m", "case=case1,case2", "repeats=4", "source.duration=60", "figures.curve_points=3", "progress=false",
            *SLURM, f"runs_dir={tmp_path / 'runs'}", "tracking.experiment=cancel", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    client = MlflowClient(tracking_uri=services["url"])
    with open(tmp_path / "first.log", "w") as log:
        sweep = subprocess.Popen([*TBEXP, *args], env=_env(env), cwd=tmp_path,
                                 stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        def running_case():
            if client.get_experiment_by_name("cancel") is None:
                return None
            rs = [r for r in _runs(client, "cancel", "case") if r.info.status == "RUNNING"]
            return rs[0] if rs else None

        victim = wait_for(running_case, what="a RUNNING case run on the server", poll=0.2)
        jid = victim.data.tags["slurm.job_id"]
        subprocess.run(["scancel", jid], env=_env(env), check=True)
        rc = sweep.wait(timeout=READY_BUDGET)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
    assert rc == 130  # a job of the sweep was cancelled: interrupted, in one line naming the job and its log
    err = [ln for ln in (tmp_path / "first.log").read_text().splitlines() if ln.startswith("tbexp: interrupted")]
    assert err and f"job {jid} ended without a result (state: CANCELLED" in err[-1] and "_log.err" in err[-1]
    killed = client.get_run(victim.info.run_id)
    assert killed.info.status == "KILLED"  # the job closed its run in scancel's grace time
    assert wait_for(lambda: not _squeue(_env(env)), what="an empty queue")
    _ok(_tbexp(args, tmp_path, env))
    from mlflow.entities import ViewType

    tests = _runs(client, "cancel", "test")
    keys = [(r.data.tags["case"], r.data.tags["theta0_deg"], r.data.tags["repeat"]) for r in tests]
    n_angles = {c: len(r.data.params["case.angles_deg"].strip("[]").split(","))
                for c, r in ((r.data.tags["case"], r) for r in _runs(client, "cancel", "case"))}
    assert sorted(n_angles) == ["case1", "case2"]
    assert len(keys) == len(set(keys)) == 4 * sum(n_angles.values())  # every test exactly once
    everything = _runs(client, "cancel", view=ViewType.ALL)
    assert [r.info.run_id for r in everything if r.info.status == "RUNNING"] == []
    cases = _runs(client, "cancel", "case")
    assert sorted(r.data.tags["case"] for r in cases) == ["case1", "case2"]
    assert all(r.info.status == "FINISHED" and r.data.tags["tbexp.complete"] == "true" for r in cases)
