"""Which step of the measurement chain biases the T-B product? (issue 18, Fig. 4 like-for-like)

The simulated source turns the model into "measurements" in steps (tbexp.sources.simulated):
release-angle scatter, restitution scatter, camera noise on θ, then θ' from θ by the
paper's chain (appendix A3: differentiation with a 10 Hz 3rd-order zero-phase Butterworth
low-pass). This module switches the steps on one at a time and cumulatively, on the same
seeds and repeats as ``tbexp paper`` (seed 0, 8 repeats), and reports the normalised
product's mean ± std per step.

    .venv/bin/python -m tbexp.design.measurement_bias [--case case2] [--angle 11.2] [--repeats 8]

The "differentiated, unfiltered" step uses ``numpy.gradient`` alone (no low-pass), which
isolates the differentiation from the filter.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..experiment.config.schema import TbexpConfig

__all__ = ["STEPS", "StepResult", "chain_step", "measurement_bias", "format_table", "grid_check"]

# name: (release rms °, restitution rms, camera noise °, velocity: exact | gradient | chain)
STEPS: dict[str, tuple[float, float, float, str]] = {
    "ideal (exact θ')": (0.0, 0.0, 0.0, "exact"),
    "differentiated, unfiltered": (0.0, 0.0, 0.0, "gradient"),
    "differentiated + 10 Hz filter (model as measured)": (0.0, 0.0, 0.0, "chain"),
    "release scatter only": (0.05, 0.0, 0.0, "exact"),
    "restitution scatter only": (0.0, 0.02, 0.0, "exact"),
    "camera noise + chain": (0.0, 0.0, 0.005, "chain"),
    "scatter (release + restitution) + chain": (0.05, 0.02, 0.0, "chain"),
    "full chain (the simulated measurements)": (0.05, 0.02, 0.005, "chain"),
}

REPEATS = TbexpConfig.repeats  # tests per angle, as `tbexp paper` (the config's default)


@dataclass(frozen=True)
class StepResult:
    step: str
    mean: float
    std: float
    n: int
    values: tuple[float, ...]
    storage_time: float = float("nan")  # mean Δt (s)
    bandwidth: float = float("nan")  # mean Δω (rad/s)


def _source(case: str, release: float, restitution: float, camera: float, velocity: str, *, repeats: int, seed: int,
            duration: float, settle: float | None):
    from ..model.cases import load_case
    from ..sources.base import make_source

    cfg = {"name": "simulated", "duration": duration, "settle": settle,  # the rest: SimulatedParams' defaults
           "noise": {"enabled": True, "release_angle_deg": release, "restitution": restitution, "angle_deg": camera},
           "differentiate": "always" if velocity == "chain" else "never"}
    return make_source(cfg, load_case(case), repeats=repeats, seed=seed)


def chain_step(case: str, theta0_deg: float, step: tuple[float, float, float, str], *, repeats: int = REPEATS, seed: int = 0,
               duration: float = 300.0, settle: float | None = 5.0) -> StepResult:
    """The normalised product of ``repeats`` tests through one configuration of the chain."""
    from ..analyzers.pipeline import analyze
    from ..sources.base import TestSpec

    release, restitution, camera, velocity = step[:4]
    src = _source(case, release, restitution, camera, velocity, repeats=repeats, seed=seed, duration=duration,
                  settle=settle)
    vals: list[float] = []
    extra: dict[str, list[float]] = {}
    for k in range(repeats):
        rec = src.load(TestSpec(case=case, theta0_deg=float(theta0_deg), repeat=k))
        if velocity == "gradient":
            dt = float(rec.t[1] - rec.t[0])
            om = np.gradient(rec.theta, dt, edge_order=2)
            rec = rec.replace(omega=om, alpha=np.gradient(om, dt, edge_order=2))
        m = analyze(rec)
        vals.append(float(m["tb_product_normalized"]))
        extra.setdefault("storage_time", []).append(float(m["storage_time"]))
        extra.setdefault("bandwidth", []).append(float(m["bandwidth"]))
        if release == restitution == camera == 0.0:  # deterministic: one repeat is all repeats
            vals = vals * repeats
            extra = {k: v * repeats for k, v in extra.items()}
            break
    v = np.array(vals)
    return StepResult(step="", mean=float(v.mean()), std=float(v.std(ddof=1)) if v.size > 1 else 0.0, n=v.size,
                      values=tuple(vals), storage_time=float(np.mean(extra["storage_time"])),
                      bandwidth=float(np.mean(extra["bandwidth"])))


def measurement_bias(case: str = "case2", theta0_deg: float = 11.2, *, repeats: int = REPEATS, seed: int = 0,
                     **kw: Any) -> list[StepResult]:
    """Every step of :data:`STEPS` at one angle (the paper run's seeds)."""
    out = []
    for name, step in STEPS.items():
        r = chain_step(case, theta0_deg, step, repeats=repeats, seed=seed, **kw)
        out.append(StepResult(step=name, mean=r.mean, std=r.std, n=r.n, values=r.values,
                              storage_time=r.storage_time, bandwidth=r.bandwidth))
    return out


def format_table(results: list[StepResult], ideal: float | None = None) -> str:
    ideal = results[0].mean if ideal is None else ideal
    lines = ["| step | Δt (s) | Δω (rad/s) | product (mean ± std) | shift from ideal |", "|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r.step} | {r.storage_time:.3f} | {r.bandwidth:.4f} | {r.mean:.4f} ± {r.std:.4f} | "
                     f"{r.mean - ideal:+.4f} |")
    return "\n".join(lines)


def grid_check(case: str, angles=None, *, repeats: int = REPEATS, seed: int = 0) -> list[dict[str, float]]:
    """Per grid angle: the repeats' mean ± std (full chain), the ideal model and the model as measured.

    ``inside`` is 1 when the model-as-measured value lies within the repeats' error bar
    (|mean − model| ≤ std), the like-for-like comparison of Fig. 4.
    """
    from ..model.cases import load_case

    angles = load_case(case)["angles_deg"] if angles is None else angles
    out = []
    for a in angles:
        full = chain_step(case, a, STEPS["full chain (the simulated measurements)"], repeats=repeats, seed=seed)
        ideal = chain_step(case, a, STEPS["ideal (exact θ')"], repeats=1)
        meas = chain_step(case, a, STEPS["differentiated + 10 Hz filter (model as measured)"], repeats=1)
        out.append({"theta0_deg": float(a), "mean": full.mean, "std": full.std, "ideal": ideal.mean,
                    "as_measured": meas.mean, "inside": float(abs(full.mean - meas.mean) <= full.std),
                    "ideal_inside": float(abs(full.mean - ideal.mean) <= full.std)})
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tbexp.design.measurement_bias", description=__doc__.split("\n")[0])
    p.add_argument("--case", default="case2")
    p.add_argument("--angle", type=float, action="append", help="release angle(s) in degrees (default 11.2)")
    p.add_argument("--repeats", type=int, default=REPEATS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--grid", action="store_true", help="also check the Case 1 and Case 2 grids (Fig. 4 like-for-like)")
    a = p.parse_args(argv)
    for ang in a.angle or [11.2]:
        print(f"\n{a.case} at {ang:g}° ({a.repeats} repeats, seed {a.seed}); normalised product Δt·Δω/1.75")
        print(format_table(measurement_bias(a.case, ang, repeats=a.repeats, seed=a.seed)))
    if a.grid:
        for case in ("case1", "case2"):
            print(f"\n{case}: repeats (full chain) vs the model curves")
            print("| θ0 (°) | repeats mean ± std | ideal model | model as measured | as measured inside the bar |")
            print("|---|---|---|---|---|")
            for r in grid_check(case, repeats=a.repeats, seed=a.seed):
                print(f"| {r['theta0_deg']:g} | {r['mean']:.4f} ± {r['std']:.4f} | {r['ideal']:.4f} | "
                      f"{r['as_measured']:.4f} | {'yes' if r['inside'] else 'NO'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
