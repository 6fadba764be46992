"""The model curves of Fig. 4: the noise-free simulation over the grid's energy range, ideal and as measured."""

from __future__ import annotations

import numpy as np

from ...sources.base import TestSpec, make_source
from ...sources.simulated import shipped_defaults
from .study import Study

__all__ = ["curve_specs", "curve_study", "measured_curve_study", "curve_plan", "CURVE_ANALYZERS"]


def curve_specs(study: Study) -> list[TestSpec]:
    """Angles of the dense noise-free curve: geometric over the grid's energy range.

    Parameters
    ----------
    study : Study
        The job.

    Returns
    -------
    list of TestSpec
        ``figures.curve_points`` angles from 0.8× the smallest to 1.05× the largest grid angle.
    """
    n = int(study.cfg["figures"]["curve_points"])
    angs = [float(a) for a in study.cfg["case"]["angles_deg"]]
    lo, hi = 0.8 * min(angs), 1.05 * max(angs)
    grid = np.geomspace(lo, hi, n) if n > 1 else np.array([hi])
    return [TestSpec(case=study.case, theta0_deg=float(round(a, 6)), repeat=0, extra={"curve": True}) for a in grid]


def curve_study(study: Study) -> Study:
    """The same job with a noise-free simulated source (the model curve of Fig. 4).

    Parameters
    ----------
    study : Study
        The job.
    """
    scfg = dict(study.cfg["source"])
    if scfg.get("name") != "simulated":  # a measured study: the model curve from the shipped simulated source
        scfg = shipped_defaults()
    scfg["noise"] = {"enabled": False, "release_angle_deg": 0.0, "restitution": 0.0, "angle_deg": 0.0}
    scfg["render"] = False
    scfg["differentiate"] = "never"
    src = make_source(scfg, study.cfg["case"], repeats=1, seed=0)
    plan, key = curve_plan(study)
    return Study(cfg={**study.cfg, "source": scfg}, runs_dir=study.runs_dir, source=src, plan=plan,
                 analysis_key=key)


#: the analyzers whose metrics the model curves draw (Fig. 4: Δω, Δt, the product, the input energy)
CURVE_ANALYZERS = ("bandwidth", "storage_time", "tb_product", "input_energy")


def curve_plan(study: Study):
    """The analysis of the model curves: only the analyzers Fig. 4 needs, with the job's parameters.

    The curves' hidden tests never run a plugin (nor any analyzer Fig. 4 does not draw), so
    a hanging or failing plugin costs nothing there. When the job's plan has none of
    :data:`CURVE_ANALYZERS` (a plan of plugins only), the job's plan is kept.

    Parameters
    ----------
    study : Study
        The job.

    Returns
    -------
    plan : AnalysisPlan
        The curves' plan.
    analysis_key : dict
        Its part of the curves' cache keys.
    """
    import dataclasses

    from ...analyzers.pipeline import AnalysisPlan
    from ..cache.fingerprint import code_version, plugin_versions

    names = [n for n in CURVE_ANALYZERS if n in study.plan.names]
    if not names:
        return study.plan, study.analysis_key
    keys = AnalysisPlan.build(names, table=study.plan.registry).names  # with their dependencies
    plan = AnalysisPlan.build(names, {k: dataclasses.asdict(p) for k, p in study.plan.params.items() if k in keys},
                              table=study.plan.registry)
    if plan.names == study.plan.names:
        return study.plan, study.analysis_key
    return plan, {"analyzers": plugin_versions(plan), "params": {n: repr(p) for n, p in plan.params.items()},
                  "code": code_version()}


def measured_curve_study(study: Study) -> Study:
    """The model curve "as measured": noise-free, but θ' from θ by the paper's chain (Fig. 4).

    The measurements' velocity comes from the tracked angle through the differentiation and
    the 10 Hz low-pass (appendix A3); the ideal curve uses the exact θ'. This curve takes the
    same chain (the study's ``source.cutoff``/``order``), without scatter or camera noise, so
    Fig. 4 compares like with like (docs/reproducing-the-paper.md, measurement-chain bias).

    Parameters
    ----------
    study : Study
        The job.
    """
    cs = curve_study(study)
    own = study.cfg["source"]
    scfg = {**cs.cfg["source"], "differentiate": "always",
            "cutoff": float(own.get("cutoff", 10.0)), "order": int(own.get("order", 3))}
    src = make_source(scfg, study.cfg["case"], repeats=1, seed=0)
    return Study(cfg={**study.cfg, "source": scfg}, runs_dir=study.runs_dir, source=src, plan=cs.plan,
                 analysis_key=cs.analysis_key)
