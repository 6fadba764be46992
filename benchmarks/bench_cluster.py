"""Benchmark: the cluster path on this machine (a one-node SLURM cluster, PostgreSQL, mlflow server).

    .venv/bin/python benchmarks/bench_cluster.py [--only logging,optuna] [--trials N] [--workers 1,2,4]

Root only (it starts slurmd and a PostgreSQL cluster: ``tests/cluster_services.py``).

- *logging*: one Case 2 job (8 repeats over its grid: 91 runs), fresh each time, logged to
  (a) SQLite (the default: one transaction through MLflow's ORM models), (b) PostgreSQL
  directly (the same one-transaction path, ``tracking.uri=postgresql+psycopg2://…``), (c) an
  ``mlflow server`` on that PostgreSQL (the public REST API: ``create_run`` + ``log_batch`` +
  ``set_terminated`` a run, four threads). Printed: the job's own ``logging`` time (from its
  timings line), the number of store calls the tracker made, and the command's wall time.
- *optuna*: the design study of ``tests/test_cluster_optuna.py`` (``+experiment=optimize_case3``,
  ``N`` trials, the study in PostgreSQL) run by 1, 2 and 4 SLURM workers (one job array, one CPU
  a task, the partition has 2): wall time from ``sbatch`` to the array leaving the queue, and
  the best value found.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from cluster_services import cluster_unavailable, create_database, mlflow_server_on, postgres_server, slurm_cluster  # noqa: E402


def _job(args: list[str], cwd: Path, env_extra: dict | None = None) -> tuple[float, dict[str, float]]:
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(env_extra or {})
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "tbexp.cli", *args], cwd=cwd, env=env, capture_output=True,
                         text=True)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    timings: dict[str, float] = {}
    for line in (out.stdout + out.stderr).splitlines():
        if "timings (s):" in line:
            timings = {k: float(v) for k, v in re.findall(r"(\w+) ([0-9.]+)", line.split("timings (s):", 1)[1])}
    return dt, timings


def bench_logging(pg_uri: str, url: str, tmp: Path, repeat: int) -> None:
    base = ["case=case2", "progress=false", "figures.enabled=false"]
    print("\n## logging one Case 2 job (91 runs)")
    print("| store | logging (s) | wall (s) |")
    print("|---|---|---|")
    for k in range(repeat):
        for name, extra, env in (
                ("SQLite (one transaction)", [], {}),
                ("PostgreSQL direct (one transaction)", [f"tracking.uri={create_database(pg_uri, f'bench{k}')}"], {}),
                ("mlflow server on PostgreSQL (REST log_batch)", [], {"MLFLOW_TRACKING_URI": url})):
            d = Path(tempfile.mkdtemp(dir=tmp))
            dt, t = _job([*base, *extra, f"runs_dir={d / 'runs'}", f"tracking.experiment=bench{k}",
                          f"hydra.run.dir={d / 'h'}"], d, env)
            print(f"| {name} | {t.get('logging', float('nan')):.2f} | {dt:.1f} |", flush=True)


def bench_optuna(services: dict, tmp: Path, n_trials: int, workers: list[int]) -> None:
    import optuna
    from test_cluster_optuna import by_state, run_workers, trials

    print(f"\n## the design study, {n_trials} trials, N SLURM workers (2 CPUs)")
    print("| workers | wall (s) | trials complete | best value |")
    print("|---|---|---|---|")
    for n in workers:
        study = f"bench-{n}-{time.monotonic_ns()}"
        dt = run_workers(services, study, n, n_trials)
        done = by_state(trials(services["optuna"], study), optuna.trial.TrialState.COMPLETE)
        print(f"| {n} | {dt:.1f} | {len(done)} | {max(t.value for t in done):.6f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default="logging,optuna")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--workers", default="1,2,4")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    reason = cluster_unavailable()
    if reason:
        sys.exit(f"bench_cluster: {reason}")
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="tbexp-bench-cluster-") as t:
        tmp = Path(t)
        with slurm_cluster(tmp / "slurm") as slurm_env, postgres_server("optuna") as (pg_uri, _):
            if "logging" in a.only:
                with mlflow_server_on(create_database(pg_uri, "server"), tmp / "mlflow") as (url, _proc):
                    bench_logging(pg_uri, url, tmp, a.repeat)
            if "optuna" in a.only:
                services = {"slurm_env": slurm_env, "optuna": pg_uri, "mlflow": create_database(pg_uri, "mlflow"),
                            "dir": tmp}
                bench_optuna(services, tmp, a.trials, [int(x) for x in a.workers.split(",")])
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
