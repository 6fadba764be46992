"""Benchmark: the paper's study (3 cases × grid × 8 repeats) fresh and cached, serial, joblib and workers=2.

    .venv/bin/python benchmarks/bench_sweeps.py [--quick] [--only serial,joblib,workers] [--repeat N]

Every configuration runs `tbexp -m case=case1,case2,case3` in a fresh runs folder (new SQLite
store, with MLflow and figures), measured as wall time of the whole command (start-up
included), then the same command again (every test in the cache, every MLflow run complete:
the rerun memo answers it without composing or running anything, docs/sweeps.md), then once
more with ``TBEXP_RERUN=full`` (the normal path: every job composed, every test found cached,
every run found logged, nothing logged twice):

- serial: one job after the other, tests one by one;
- joblib: Hydra's joblib launcher, 2 jobs at a time (hydra/launcher=joblib n_jobs=2);
- workers=2: one job at a time, its tests in a pool of 2 processes (the paper study's target).

Ratios are against the fresh run of the same configuration, measured in the same run of this
script; with ``--repeat N`` every configuration is measured N times (each in a new runs folder)
and the medians are printed, with the load average before and after (the machine is shared).
A new SQLite store is a copy of an empty one MLflow made once per MLflow version
(:mod:`tbexp.tracking.template`); the script says whether that template existed before. The shares of logging and figures come from the jobs' own timings (``logging``,
``case_figures``, ``sum_figures``: summed over the jobs) over the fresh run's wall time.
Last, the MLflow store transactions and store calls of one Case 2 job are counted in-process.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TBEXP = [sys.executable, "-m", "tbexp.cli"]
HIT = "nothing changed since"  # the rerun memo's line (tbexp.experiment.cache.memo)
CONFIGS = {
    "serial": [],
    "joblib": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"],
    "workers": ["workers=2"],
}


def run(args: list[str], runs: Path, cwd: Path, *, full: bool = False) -> tuple[float, str]:
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.pop("TBEXP_RERUN", None)
    if full:
        env["TBEXP_RERUN"] = "full"  # the normal path: compose, find every test cached and every run logged
    t0 = time.perf_counter()
    out = subprocess.run(TBEXP + args + [f"runs_dir={runs}", "progress=false"], cwd=cwd, env=env,
                         capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return dt, out.stdout


def split(stdout: str) -> dict[str, float]:
    """The jobs' own timings, summed over the jobs."""
    tot: dict[str, float] = {}
    for line in stdout.splitlines():
        if line.startswith("timings (s):"):
            for k, v in re.findall(r"(\w+) ([0-9.]+)", line[len("timings (s):"):]):
                tot[k] = tot.get(k, 0.0) + float(v)
    return tot


COUNT = r'''
import collections, sys, tempfile
from pathlib import Path
import sqlalchemy.orm
counts = collections.Counter()
orig = sqlalchemy.orm.Session.commit
def commit(self, *a, **k):
    counts["transactions"] += 1
    return orig(self, *a, **k)
sqlalchemy.orm.Session.commit = commit
from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore
WRITES = ("create_run", "log_batch", "update_run_info", "set_tag", "log_inputs", "delete_run")
for name in WRITES:
    f = getattr(SqlAlchemyStore, name)
    def wrap(*a, __f=f, **k):
        counts["store writes"] += 1
        return __f(*a, **k)
    setattr(SqlAlchemyStore, name, wrap)
sys.path.insert(0, sys.argv[1])
from helpers import compose_cfg
from tbexp.experiment.jobs.job import run_job
cfg = compose_cfg(["case=case2", "progress=false", "tracking.experiment=count"], runs_dir=Path(tempfile.mkdtemp()))
run_job(cfg)
import json
print("COUNTS", json.dumps(dict(counts)))
'''


STORE = r'''
import json, sys, tempfile, time
from pathlib import Path
from mlflow.tracking import MlflowClient
from tbexp.tracking.template import seed_store
d = Path(tempfile.mkdtemp())
t0 = time.perf_counter()
MlflowClient(tracking_uri=f"sqlite:///{d / 'a.db'}").search_experiments()  # MLflow's migrations
t1 = time.perf_counter()
seed_store(d / "b.db")  # the template (made above if missing: then this is a copy of it)
MlflowClient(tracking_uri=f"sqlite:///{d / 'b.db'}").search_experiments()
t2 = time.perf_counter()
print("STORE", json.dumps({"mlflow": t1 - t0, "template": t2 - t1}))
'''


def store_creation() -> dict[str, float]:
    """Wall time of a new SQLite store made by MLflow and copied from tbexp's template (MLflow imported)."""
    out = subprocess.run([sys.executable, "-c", STORE], capture_output=True, text=True, cwd=tempfile.gettempdir())
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    line = [x for x in out.stdout.splitlines() if x.startswith("STORE")][-1]
    return json.loads(line[len("STORE "):])


def store_calls() -> dict[str, int]:
    """Store transactions and write calls of one Case 2 job (80 tests), counted in-process."""
    out = subprocess.run([sys.executable, "-c", COUNT, str(ROOT / "tests")], capture_output=True, text=True,
                         cwd=tempfile.gettempdir())
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    line = [x for x in out.stdout.splitlines() if x.startswith("COUNTS")][-1]
    return json.loads(line[len("COUNTS "):])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 repeats instead of 8")
    ap.add_argument("--only", default="serial,joblib,workers", help="comma-separated configurations")
    ap.add_argument("--repeat", type=int, default=1, help="measure each configuration N times; print medians")
    a = ap.parse_args()
    base = ["-m", "case=case1,case2,case3"] + (["repeats=2"] if a.quick else [])
    tmp = Path(tempfile.mkdtemp(prefix="tbexp-bench-"))
    rows = []
    from tbexp.tracking.template import template_path

    tpl = template_path()
    had_template = bool(tpl and tpl.exists())
    load0 = os.getloadavg()
    try:
        dt0, _ = run(["--help"], tmp / "none", tmp)
        for name in a.only.split(","):
            fresh_s, cached_s, full_s, ts, hits = [], [], [], [], 0
            for k in range(max(1, a.repeat)):
                runs = tmp / f"{name}-{k}"
                args = base + CONFIGS[name] + [f"hydra.sweep.dir={runs}/sweep"]
                fresh, out = run(args, runs, tmp)
                cached, again = run(args, runs, tmp)  # the same command: answered by the rerun memo
                full, _ = run(args, runs, tmp, full=True)  # the same command with TBEXP_RERUN=full
                hits += HIT in again
                fresh_s.append(fresh)
                cached_s.append(cached)
                full_s.append(full)
                ts.append(split(out))
                shutil.rmtree(runs, ignore_errors=True)
            keys = {k for t in ts for k in t}
            t = {k: statistics.median(x.get(k, 0.0) for x in ts) for k in keys}
            rows.append((name, statistics.median(fresh_s), statistics.median(cached_s), t,
                         statistics.median(c / f for c, f in zip(cached_s, fresh_s, strict=True)),
                         statistics.median(full_s), statistics.median(c / f for c, f in zip(full_s, fresh_s, strict=True)),
                         f"{hits}/{max(1, a.repeat)}"))
        calls = store_calls()
        new_store = store_creation()
        n = 2 if a.quick else 8
        load1 = os.getloadavg()
        print(f"\nthe paper's study: 3 cases, {n} repeats per angle ({30 * n} tests), MLflow (SQLite) and figures on; "
              f"median of {max(1, a.repeat)}; load average {load0[0]:.1f} before, {load1[0]:.1f} after "
              f"({os.cpu_count()} cores); MLflow store template {'present' if had_template else 'made in this run'}\n")
        print(f"{'configuration':12s} {'fresh (s)':>9s} {'cached (s)':>10s} {'cached/fresh':>12s} {'memo':>5s} "
              f"{'full (s)':>8s} {'full/fresh':>10s} {'tests':>7s} {'logging':>8s} {'figures':>8s} {'log+fig share':>13s}")
        for name, fresh, cached, t, ratio, full, full_ratio, hits in rows:
            figs = t.get("case_figures", 0.0) + t.get("sum_figures", 0.0)
            share = (t.get("logging", 0.0) + figs) / fresh
            print(f"{name:12s} {fresh:9.2f} {cached:10.2f} {ratio:11.3f}x {hits:>5s} {full:8.2f} {full_ratio:9.3f}x "
                  f"{t.get('tests', 0):7.2f} {t.get('logging', 0):8.2f} {figs:8.2f} {100 * share:12.1f}%")
        print(f"{'start-up':12s} {dt0:9.2f}   (tbexp --help)")
        print(f"new SQLite store: {new_store['mlflow']:.2f} s by MLflow's migrations, "
              f"{new_store['template']:.2f} s copied from the template")
        print(f"\none Case 2 job (80 tests, 91 runs): {calls.get('transactions', 0)} store transactions, "
              f"{calls.get('store writes', 0)} store write calls")
        print("(cached: the same command again, answered by the rerun memo when nothing changed ('memo': how many "
              "of the reruns were); full: the same command once more with TBEXP_RERUN=full, the normal path that "
              "composes every job and finds every test cached and every run logged. tests/logging/figures: summed "
              "over the three jobs from their own timings; in parallel runs they overlap. Targets: log+fig share "
              "<= 20 %, cached/fresh <= 0.05 serial and <= 0.10 joblib, workers=2 fresh <= 15 s)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
