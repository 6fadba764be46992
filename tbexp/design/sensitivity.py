"""One-at-a-time sensitivity of a design objective around a design point.

    .venv/bin/python -m tbexp.design.sensitivity [--experiment optimize_case3] [--step 0.1] \
        case.barrier.clearance=0.03 case.magnets.strength=5e-7 ...

Each searched parameter (the experiment's ``hydra.sweeper.params``) is moved by ± ``step``
of its search interval (clipped to the bounds) with the others fixed at the design point;
the objective is recomputed from a noise-free study (same grid and record as the sweep,
tracking off). Prints one markdown row per parameter: the objective at −/+, the
finite-difference slope per unit of the interval, and whether a bound is active.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

__all__ = ["evaluate", "sensitivity"]


def _compose(experiment: str, overrides: list[str]):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ..experiment.config.schema import register_schemas
    from ..model.cases import conf_dir

    register_schemas()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):
        cfg = compose(config_name="config", overrides=[f"+experiment={experiment}", *overrides],
                      return_hydra_config=True)
    return cfg


def evaluate(experiment: str, point: dict[str, Any], runs_dir: Path) -> float:
    """The (first) objective of one design point, tracking off (results cached in runs_dir)."""
    from omegaconf import OmegaConf

    from ..experiment.run.runner import run_study
    from ..experiment.run.study import to_container
    from .objective import ObjectiveSpec, objective_values, with_target_angles

    ov = [f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}" for k, v in point.items()]
    cfg = _compose(experiment, ov + ["tracking.enabled=false", "progress=false", f"runs_dir={runs_dir}"])
    c = to_container(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]))
    spec = ObjectiveSpec.from_config(c["objective"])
    c = to_container(with_target_angles(c))  # as the app does: tests at the target energies
    out = run_study(c)
    rows = out.rows if spec.feasible(c["case"]) else []
    return objective_values(rows, spec)[0]


def bounds(experiment: str) -> dict[str, tuple[float, float]]:
    cfg = _compose(experiment, [])
    out = {}
    for k, v in cfg.hydra.sweeper.params.items():
        m = re.search(r"interval\(\s*([^,]+),\s*([^)]+)\)", str(v or ""))
        if m:
            out[k] = (float(m.group(1)), float(m.group(2)))
    return out


def sensitivity(experiment: str, point: dict[str, float], *, step: float = 0.1, runs_dir: Path) -> list[dict]:
    b = bounds(experiment)
    base = evaluate(experiment, point, runs_dir)
    rows = []
    for k, (lo, hi) in b.items():
        x = float(point[k])
        h = step * (hi - lo)
        xm, xp = max(lo, x - h), min(hi, x + h)
        fm = evaluate(experiment, {**point, k: xm}, runs_dir)
        fp = evaluate(experiment, {**point, k: xp}, runs_dir)
        rows.append({"param": k, "value": x, "lo": lo, "hi": hi, "minus": fm, "plus": fp, "base": base,
                     "slope": (fp - fm) / ((xp - xm) / (hi - lo)) if xp > xm else float("nan"),
                     "at_bound": x <= lo + 1e-3 * (hi - lo) or x >= hi - 1e-3 * (hi - lo)})
    return rows


def main(argv: list[str] | None = None) -> int:
    import tempfile

    p = argparse.ArgumentParser(prog="python -m tbexp.design.sensitivity")
    p.add_argument("--experiment", default="optimize_case3")
    p.add_argument("--step", type=float, default=0.1)
    p.add_argument("--runs", type=Path, default=None)
    p.add_argument("point", nargs="+", help="key=value of the design point")
    a = p.parse_args(argv)
    point = {k: float(v) for k, v in (s.split("=", 1) for s in a.point)}
    runs = a.runs or Path(tempfile.mkdtemp(prefix="tbexp-sens-"))
    rows = sensitivity(a.experiment, point, step=a.step, runs_dir=runs)
    print(f"objective at the design point: {rows[0]['base']:.5g}")
    print("| parameter | value | bounds | objective −step | objective +step | slope per interval | at a bound |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['param']} | {r['value']:.4g} | [{r['lo']:g}, {r['hi']:g}] | {r['minus']:.4f} | {r['plus']:.4f} | "
              f"{r['slope']:+.3f} | {'yes' if r['at_bound'] else 'no'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
