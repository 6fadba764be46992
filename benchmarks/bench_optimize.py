"""Optuna design study vs the design grid, measured in the same run (issue 18).

    .venv/bin/python benchmarks/bench_optimize.py [--trials 40] [--runs DIR]

1. ``tbexp -m +experiment=optimize_case3 hydra.sweeper.n_trials=N`` (TPE, 2 trials at a time on
   the joblib launcher), wall time measured;
2. ``tbexp -m +experiment=design`` (the 36-point grid: clearance x restitution x strength) on the
   same angle grid, record and objective (``objective=`` from optimize_case3.yaml), joblib;
3. the best sub-impact product of each, read back from the Optuna storage and from the
   ``objective`` metric of the design jobs' MLflow runs.

Prints one JSON line with the wall times and both best values (docs/design.md quotes it).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    import yaml

    p = argparse.ArgumentParser()
    p.add_argument("--trials", type=int, default=40)
    p.add_argument("--runs", type=Path, default=None)
    p.add_argument("--skip-optimize", action="store_true", help="reuse the study already in --runs")
    a = p.parse_args(argv)
    runs = (a.runs or Path(tempfile.mkdtemp(prefix="tbexp-bench-opt-"))).resolve()
    runs.mkdir(parents=True, exist_ok=True)
    exe = str(Path(sys.executable).with_name("tbexp"))
    opt = yaml.safe_load((ROOT / "conf/experiment/optimize_case3.yaml").read_text())
    angles = "[" + ",".join(str(x) for x in opt["case"]["angles_deg"]) + "]"
    obj = {k: v for k, v in opt["objective"].items() if v is not None}
    obj_override = "++objective={" + ",".join(f"{k}:{v}" for k, v in obj.items()) + "}"

    t0 = time.perf_counter()
    if not a.skip_optimize:
        with open(runs / "optimize.log", "w") as out:
            rc = subprocess.run([exe, "-m", "+experiment=optimize_case3", f"hydra.sweeper.n_trials={a.trials}",
                                 f"runs_dir={runs}", "progress=false"], cwd=runs,
                                stdout=out, stderr=subprocess.STDOUT).returncode
        if rc not in (0, 3):  # 3: some trials had failed tests (e.g. a design captured on the block)
            raise SystemExit(f"optimisation failed with exit {rc}: see {runs / 'optimize.log'}")
    t1 = time.perf_counter()
    with open(runs / "design.log", "w") as out:
        subprocess.run([exe, "-m", "+experiment=design", "hydra/launcher=joblib", f"case.angles_deg={angles}",
                        obj_override, f"runs_dir={runs}", "progress=false", "tracking.experiment=tbexp-design-bench",
                        "hydra.sweep.subdir=${hydra.job.num}"],
                       cwd=runs, stdout=out, stderr=subprocess.STDOUT)
    t2 = time.perf_counter()

    import optuna
    from mlflow.tracking import MlflowClient

    study = optuna.load_study(study_name=opt["hydra"]["sweeper"]["study_name"], storage=f"sqlite:///{runs / 'optuna.db'}")
    client = MlflowClient(f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name("tbexp-design-bench")
    design = [r for r in client.search_runs([exp.experiment_id], max_results=1000) if "objective" in r.data.metrics]
    best_design = max(design, key=lambda r: r.data.metrics["objective"])
    out = {
        "trials": a.trials,
        "optimize_wall_s": None if a.skip_optimize else round(t1 - t0, 1),
        "design_wall_s": round(t2 - t1, 1),
        "design_points": len(design),
        "best_optuna": study.best_value,
        "best_optuna_params": study.best_params,
        "best_optuna_trial": study.best_trial.number,
        "best_design": best_design.data.metrics["objective"],
        "best_design_overrides": best_design.data.tags.get("tbexp.overrides"),
        "runs": str(runs),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
