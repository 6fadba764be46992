"""Design objectives computed from a simulated study's per-angle rows.

A study (one Hydra job) gives, per release angle, the input energy E, the normalised
product Δt·Δω/1.75 and the number of impacts. The app adds to the job's grid the release
angles of the target energies (:func:`with_target_angles`), and an objective reads the
product of the test at the target energy, on one side of the impact onset:

- ``sub_impact``: the product at ``energy`` (default 1e-2), which must not impact. Maximise it.
- ``above_impact``: the product at ``energy_above`` (default 3e-2), which must impact. Minimise it.

(Without a test at the target, e.g. rows from another study, the product is interpolated in
log E between the two bracketing grid angles on the requested side.)
- ``range``: both, for a two-objective study (NSGA-II): the widest tunable range.

A design that has no such bracket (impacts start below the target, or the grid does not
reach it), or that breaks a physical constraint (:meth:`ObjectiveSpec.feasible`), gets ``penalty`` (default 0 for ``sub_impact``, 2 for ``above_impact``): worse than
every real design, so the sampler learns to avoid it, and never a NaN that would fail the trial.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["ObjectiveSpec", "product_at_energy", "objective_values", "objective_from_job", "target_angles",
           "with_target_angles"]

PRODUCT = "tb_product_normalized_mean"
ENERGY = "input_energy_mean"
IMPACTS = "n_impacts_mean"
KINDS = ("sub_impact", "above_impact", "range")


@dataclass(frozen=True)
class ObjectiveSpec:
    """What to optimise (the ``objective`` section of a config)."""

    kind: str = "sub_impact"
    energy: float = 1e-2
    energy_above: float = 3e-2
    penalty_sub: float = 0.0
    penalty_above: float = 2.0
    stack_setback: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"objective.kind: one of {list(KINDS)}, got {self.kind!r}")
        for key in ("energy", "energy_above"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"objective.{key}: a positive energy (J kg^-1 m^-2), got {v!r}")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> ObjectiveSpec:
        known = {"kind", "energy", "energy_above", "penalty_sub", "penalty_above", "stack_setback"}
        ignored = {"trial", "study"}  # set by the sweeper for bookkeeping
        unknown = sorted(set(cfg) - known - ignored)
        if unknown:
            raise ValueError(f"objective: unknown key(s) {unknown}; known: {sorted(known)}")
        return cls(**{k: v for k, v in cfg.items() if k in known})

    def feasible(self, case: Mapping[str, Any]) -> bool:
        """The stacks stand in front of the block's face (they cannot sit inside the block).

        With ``stack_setback`` = s (m) set, a design needs magnets.offset ≤ clearance + s:
        s = R_ball − (stack radius) puts the stacks' far side flush with the block's face.
        """
        if self.stack_setback is None:
            return True
        mags = case.get("magnets") or {}
        bar = case.get("barrier") or {}
        if mags.get("model") in (None, "none") or mags.get("offset") is None or not bar.get("enabled", False):
            return True
        return float(mags["offset"]) <= float(bar["clearance"]) + float(self.stack_setback)

    @property
    def directions(self) -> tuple[str, ...]:
        return {"sub_impact": ("maximize",), "above_impact": ("minimize",),
                "range": ("maximize", "minimize")}[self.kind]


def target_angles(case: Mapping[str, Any], spec: ObjectiveSpec) -> list[float]:
    """Release angles (degrees, rounded to 1e-6) whose input energies are the targets.

    The app adds them to the job's grid (:func:`with_target_angles`), so the objective reads
    the product at exactly the target energy instead of interpolating between grid angles
    (which made it depend on where the grid falls relative to the impact onset).
    """
    from ..model.cases import case_model
    from ..model.landscape import release_angle_for_energy

    model = case_model(dict(case))
    out = []
    for e in (spec.energy, spec.energy_above):
        try:
            out.append(round(math.degrees(release_angle_for_energy(model, e)), 6))
        except (ValueError, RuntimeError):  # not reachable from this side: no test
            continue
    return out


def with_target_angles(cfg: Any) -> Any:
    """A copy of the job config with the objective's target angles added to ``case.angles_deg``."""
    from omegaconf import OmegaConf

    from ..experiment.run.study import to_container

    c = to_container(cfg) if not isinstance(cfg, dict) else cfg
    spec = ObjectiveSpec.from_config(c.get("objective") or {})
    extra = target_angles(c["case"], spec)
    new = OmegaConf.create(c) if not OmegaConf.is_config(cfg) else cfg.copy()
    OmegaConf.set_struct(new, False)
    new.case.angles_deg = sorted({float(a) for a in list(new.case.angles_deg) + extra})
    return new


def product_at_energy(rows: Sequence[Mapping[str, Any]], energy: float, *, impacting: bool,
                      rtol: float = 1e-6) -> float | None:
    """The normalised product at ``energy``: the test at that energy, else interpolated.

    A row within ``rtol`` of ``energy`` decides alone: its product if it is on the requested
    side of the impact onset (``impacting``), else ``None``. Otherwise the product is
    interpolated in log E between the two neighbouring rows that bracket ``energy``, both on
    the requested side; ``None`` when no such bracket exists.
    """
    for r in rows:
        e, n = r.get(ENERGY), r.get(IMPACTS)
        if e is not None and n is not None and math.isfinite(float(e)) and abs(float(e) / energy - 1) <= rtol:
            p = float(r.get(PRODUCT, math.nan) if r.get(PRODUCT) is not None else math.nan)
            return p if (float(n) > 0) == impacting and math.isfinite(p) else None
    pts = []
    for r in rows:
        e, p, n = r.get(ENERGY), r.get(PRODUCT, math.nan), r.get(IMPACTS)
        if e is None or n is None:
            continue
        p = math.nan if p is None else p
        e, p, n = float(e), float(p), float(n)
        if math.isfinite(e) and math.isfinite(n) and e > 0:  # a failed test (no product) still separates
            pts.append((e, p, n > 0))
    pts.sort()
    ok = math.isfinite
    for (e0, p0, i0), (e1, p1, i1) in zip(pts, pts[1:], strict=False):
        if e0 <= energy <= e1 and i0 == impacting and i1 == impacting and ok(p0) and ok(p1):
            if e1 == e0:
                return p0
            w = math.log(energy / e0) / math.log(e1 / e0)
            return (1 - w) * p0 + w * p1
    for e, p, i in pts:
        if e == energy and i == impacting and ok(p):
            return p
    return None


def objective_values(rows: Sequence[Mapping[str, Any]], spec: ObjectiveSpec) -> tuple[float, ...]:
    """The objective value(s) of a study's rows, in the order of ``spec.directions``."""
    sub = product_at_energy(rows, spec.energy, impacting=False)
    above = product_at_energy(rows, spec.energy_above, impacting=True)
    sub = spec.penalty_sub if sub is None else sub
    above = spec.penalty_above if above is None else above
    return {"sub_impact": (sub,), "above_impact": (above,), "range": (sub, above)}[spec.kind]


def objective_from_job(result: Mapping[str, Any], cfg: Any) -> float | tuple[float, ...]:
    """What the Hydra app returns to a sweeper: the objective of the job ``run_job`` just ran.

    Also logs the value(s) as metrics ``objective`` (``objective_1``…) and the trial number as
    a tag into the job's MLflow run, when it has one.
    """
    from ..experiment.run.study import resolve_runs_dir, to_container

    c = to_container(cfg) if not isinstance(cfg, dict) else cfg
    ocfg = dict(c.get("objective") or {})
    spec = ObjectiveSpec.from_config(ocfg)
    # infeasible: the penalties (the study learns the constraint)
    values = objective_values(result["rows"] if spec.feasible(c.get("case", {})) else [], spec)
    run_id = result.get("run_id")
    if run_id:
        from ..tracking.mlflow_tracker import MlflowTracker, tracker_from_config

        tracker = tracker_from_config(c.get("tracking", {}), resolve_runs_dir(c))
        if isinstance(tracker, MlflowTracker):  # else tracking is off
            names = ["objective"] + [f"objective_{i}" for i in range(1, len(values))]
            tags = {"tbexp.objective": spec.kind}
            if ocfg.get("trial") is not None:
                tags["optuna.trial"] = str(ocfg["trial"])
            if ocfg.get("study") is not None:
                tags["optuna.study"] = str(ocfg["study"])
            tracker.log(run_id, metrics=dict(zip(names, values, strict=False)), tags=tags)
    print("objective: " + ", ".join(f"{d} {v:.6g}" for d, v in zip(spec.directions, values, strict=False)))
    return values[0] if len(values) == 1 else tuple(values)
