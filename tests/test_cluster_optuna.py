"""The design study spread over SLURM workers: one Optuna study in PostgreSQL, N sweepers.

Each worker is a task of one SLURM job array running ``tbexp -m +experiment=optimize_case3``
with ``hydra.sweeper.storage`` in a PostgreSQL database started here; every worker pulls
trials from the shared study until its ``n_trials`` are finished or running. The runs go
straight to another PostgreSQL database (MLflow's SQLAlchemy store, one transaction a job).
Real services only (``tests/cluster_services.py``); skipped with the reason where they cannot run.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import time
from pathlib import Path

import optuna
import pytest
from cluster_services import (
    cluster_unavailable,
    create_database,
    postgres_pid,
    postgres_server,
    slurm_cluster,
    slurm_daemons_alive,
    wait_for,
)
from conftest import READY_BUDGET, alive
from helpers import TBEXP

pytestmark = [pytest.mark.integration, pytest.mark.cluster]

#: the small design study of tests/test_optimize.py (a trial: four angles plus the target angles, 40 s records)
DESIGN = ["-m", "+experiment=optimize_case3", "hydra/launcher=basic", "hydra.sweeper.n_jobs=1", "source.duration=40",
          "case.angles_deg=[3.0,3.5,6.0,7.5]", "progress=false", "objective.energy_above=4e-2",
          "hydra.sweeper.figures=false"]


@pytest.fixture(scope="module")
def services(tmp_path_factory):
    reason = cluster_unavailable()
    if reason:
        pytest.skip(reason)
    d = tmp_path_factory.mktemp("optuna-cluster")
    with slurm_cluster(d / "slurm") as slurm_env, postgres_server("optuna") as (pg_uri, pg_data):
        pid = postgres_pid(pg_data)
        yield {"slurm_env": slurm_env, "optuna": pg_uri, "mlflow": create_database(pg_uri, "mlflow"), "dir": d}
    left = [f"{name} still runs" for name in slurm_daemons_alive(d / "slurm")]
    left += [f"postgres {pid} still runs"] if pid and alive(pid) else []
    ps = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True, check=True).stdout
    left += [ln.strip() for ln in ps.splitlines() if str(d) in ln or str(pg_data) in ln]
    assert not left, left


def worker_command(study: str, n_trials: int, runs: Path, storage: str, tracking: str) -> str:
    """The shell command of one worker (``%a``-free: the sweep folder uses SLURM_ARRAY_TASK_ID)."""
    args = [*TBEXP, *DESIGN, f"hydra.sweeper.n_trials={n_trials}",
            f"hydra.sweeper.study_name={study}", f"hydra.sweeper.storage={storage}", f"tracking.uri={tracking}",
            f"tracking.experiment={study}", f"runs_dir={runs}",
            f"hydra.sweep.dir={runs.parent / 'sweeps' / study}/${{oc.env:SLURM_ARRAY_TASK_ID}}"]
    return " ".join(shlex.quote(a) for a in args)


def submit_workers(env: dict, n: int, command: str, logs: Path) -> str:
    """``sbatch --array=0-(n-1)`` of ``command``; the array's job id."""
    logs.mkdir(parents=True, exist_ok=True)
    out = subprocess.run(["sbatch", "--parsable", f"--array=0-{n - 1}", "--cpus-per-task=1", "-J", "tbexp-worker",
                          "-o", str(logs / "%A_%a.out"), "--wrap", command],
                         env=env, capture_output=True, text=True, check=True)
    return out.stdout.strip().split(";")[0]


def queue(env: dict, job: str) -> list[str]:
    out = subprocess.run(["squeue", "-h", "-r", "-o", "%i", "-j", job], env=env, capture_output=True, text=True)
    return out.stdout.split() if out.returncode == 0 else []


def trials(storage: str, study: str):
    return optuna.load_study(study_name=study, storage=storage).get_trials(deepcopy=False)


def by_state(ts, state):
    return [t for t in ts if t.state == state]


def _env(extra: dict) -> dict:
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(extra)
    return env


def run_workers(services, study: str, n_workers: int, n_trials: int) -> float:
    """Submit ``n_workers`` workers of a new study, wait until the array has left the queue; the wall time."""
    env = _env(services["slurm_env"])
    d = services["dir"]
    cmd = worker_command(study, n_trials, d / "runs", services["optuna"], services["mlflow"])
    t0 = time.monotonic()
    job = submit_workers(env, n_workers, cmd, d / "logs" / study)
    wait_for(lambda: not queue(env, job), budget=3 * READY_BUDGET, what=f"the workers of {study} to end")
    return time.monotonic() - t0


def test_two_slurm_workers_finish_one_postgresql_study_with_every_trial_once_and_the_one_worker_best(services):
    n = 8
    run_workers(services, "one", 1, n)
    run_workers(services, "two", 2, n)
    best = {}
    for study in ("one", "two"):
        ts = trials(services["optuna"], study)
        done = by_state(ts, optuna.trial.TrialState.COMPLETE)
        assert len(done) == n and len(ts) == n, [(t.number, t.state) for t in ts]
        assert len({tuple(sorted(t.params.items())) for t in done}) == n  # no design evaluated twice
        best[study] = max(t.value for t in done)
    two = trials(services["optuna"], "two")
    owners = {t.user_attrs["tbexp.slurm_job"] for t in two}
    assert len(owners) == 2  # both workers pulled trials
    # With 8 trials TPE is still in its random start-up (10 trials): task 0 of the array draws
    # the lone worker's designs (the same seed), task 1 others (seed + 1000). So task 0's designs
    # are the lone worker's first ones, with the same values to the last bit...
    one = sorted(trials(services["optuna"], "one"), key=lambda t: t.number)
    task0 = sorted((t for t in two if t.user_attrs["tbexp.slurm_job"].endswith("_0")), key=lambda t: t.number)
    assert task0 and [(t.params, t.value) for t in task0] == [(t.params, t.value) for t in one[:len(task0)]]
    # ...and the best values differ only by what each study found in its other designs (Optuna's
    # noise here: which random designs were drawn; measured 0.9995 vs 1.0216: docs/performance.md)
    assert abs(best["two"] - best["one"]) <= 0.15 * max(best.values()), best


def test_a_worker_cancelled_mid_trial_loses_no_trial_and_a_rerun_counts_none_twice(services):
    env = _env(services["slurm_env"])
    d, storage, study, n = services["dir"], services["optuna"], "cancel", 8
    cmd = worker_command(study, n, d / "runs", storage, services["mlflow"])
    job = submit_workers(env, 2, cmd, d / "logs" / study)

    def victim():  # a trial of task 1 running, once some trial is complete
        try:
            ts = trials(storage, study)
        except KeyError:
            return None
        if not by_state(ts, optuna.trial.TrialState.COMPLETE):
            return None
        mine = [t for t in by_state(ts, optuna.trial.TrialState.RUNNING)
                if t.user_attrs.get("tbexp.slurm_job") == f"{job}_1"]
        return mine[0] if mine else None

    def frozen_victim():  # worker 1 stopped (SIGSTOP) while its trial is still RUNNING in the storage
        t = victim()
        if t is None:
            return None
        subprocess.run(["scancel", "--full", "--signal=STOP", f"{job}_1"], env=env, check=True)
        time.sleep(2.0)  # a commit already on its way to PostgreSQL lands before we look
        now = trials(storage, study)[t.number]
        if now.state == optuna.trial.TrialState.RUNNING:
            return t
        subprocess.run(["scancel", "--full", "--signal=CONT", f"{job}_1"], env=env, check=True)
        return None  # the trial ended between the look and the stop: try the next one

    # A trial takes well under a second: stopping the worker first makes sure it dies mid-trial.
    killed = wait_for(frozen_victim, budget=3 * READY_BUDGET, poll=0.2, what="a running trial of worker 1")
    subprocess.run(["scancel", f"{job}_1"], env=env, check=True)
    wait_for(lambda: not queue(env, job), budget=3 * READY_BUDGET, what="the workers to end")
    # the same command again (one worker): it finds the dead worker's trial if the survivor did not
    job2 = submit_workers(env, 1, cmd, d / "logs" / study)
    wait_for(lambda: not queue(env, job2), budget=3 * READY_BUDGET, what="the rerun to end")
    ts = trials(storage, study)
    done = by_state(ts, optuna.trial.TrialState.COMPLETE)
    assert len(done) == n
    assert by_state(ts, optuna.trial.TrialState.RUNNING) == [] and by_state(ts, optuna.trial.TrialState.WAITING) == []
    k = ts[killed.number]
    assert k.state == optuna.trial.TrialState.FAIL and k.user_attrs["tbexp.stale"]
    retries = [t for t in done if t.user_attrs.get("tbexp.retry_of") == killed.number]
    assert len(retries) == 1 and retries[0].params == killed.params
    assert len({tuple(sorted(t.params.items())) for t in done}) == n
