"""Benchmark: the paper's full study (3 cases x grid x 8 repeats) serial vs parallel, and a cached rerun.

    .venv/bin/python benchmarks/bench_sweeps.py [--quick]

Each configuration runs `tbexp -m case=case1,case2,case3` from scratch in a fresh runs folder
(new SQLite store), measured as wall time of the whole command (start-up included):

- serial: one job after the other, tests one by one;
- joblib: Hydra's joblib launcher, 2 jobs at a time (hydra/launcher=joblib n_jobs=2);
- workers: one job at a time, its tests in a pool of 2 processes (workers=2);
- rerun: the serial command again on the finished store: every test from the cache, every
  MLflow run found complete and reused (nothing logged twice).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TBEXP = [sys.executable, "-m", "tbexp.cli"]


def run(args: list[str], runs: Path, cwd: Path) -> tuple[float, str]:
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    t0 = time.perf_counter()
    out = subprocess.run(TBEXP + args + [f"runs_dir={runs}", "progress=false"], cwd=cwd, env=env,
                         capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return dt, out.stdout


def split(stdout: str) -> dict[str, float]:
    tot: dict[str, float] = {}
    for line in stdout.splitlines():
        if line.startswith("timings (s):"):
            for k, v in re.findall(r"(\w+) ([0-9.]+)", line[len("timings (s):"):]):
                tot[k] = tot.get(k, 0.0) + float(v)
    return tot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 repeats instead of 8")
    a = ap.parse_args()
    base = ["-m", "case=case1,case2,case3"] + (["repeats=2"] if a.quick else [])
    tmp = Path(tempfile.mkdtemp(prefix="tbexp-bench-"))
    rows = []
    try:
        configs = [
            ("serial", base),
            ("joblib (2 jobs)", base + ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]),
            ("workers=2 (in-job pool)", base + ["workers=2"]),
        ]
        serial_runs = None
        for name, args in configs:
            runs = tmp / name.split()[0].replace("=", "")
            dt, out = run(args + [f"hydra.sweep.dir={runs}/sweep"], runs, tmp)
            rows.append((name, dt, split(out)))
            if name == "serial":
                serial_runs = runs
        dt, out = run(base + [f"hydra.sweep.dir={serial_runs}/sweep"], serial_runs, tmp)
        rows.append(("rerun, all cached", dt, split(out)))
        dt0, _ = run(["--help"], tmp / "none", tmp)
        ref = rows[0][1]
        print(f"\nthe paper's study: 3 cases, {'2' if a.quick else '8'} repeats per angle (256 tests with 8)\n")
        print(f"{'configuration':26s} {'wall (s)':>9s} {'vs serial':>10s} {'tests':>8s} {'curve':>7s} {'logging':>8s}")
        for name, dt, t in rows:
            print(f"{name:26s} {dt:9.2f} {dt / ref:9.2f}x {t.get('tests', 0):8.2f} {t.get('curve', 0):7.2f} "
                  f"{t.get('logging', 0):8.2f}")
        print(f"{'start-up (tbexp --help)':26s} {dt0:9.2f} {dt0 / ref:9.2f}x")
        print("\n(tests/curve/logging: summed over the three jobs from their own timings; in parallel runs they overlap)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
