"""The framework's studies behind ``tbexp paper``: composed configs, ``run_study``, noise-free runs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["compose_case", "run_cases", "noise_free", "simulated_defaults"]


def compose_case(case: str, overrides: Sequence[str] = (), *, runs_dir: Path | None = None):
    """The composed, schema-validated Hydra config of one case (what ``tbexp case=…`` gets)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ..experiment.config.schema import register_schemas
    from ..model.cases import conf_dir

    register_schemas()
    GlobalHydra.instance().clear()
    ov = [f"case={case}", *overrides]
    if runs_dir is not None:
        ov.append(f"runs_dir={Path(runs_dir).resolve()}")
    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):
        return compose(config_name="config", overrides=ov)


@lru_cache(maxsize=1)
def simulated_defaults() -> Mapping[str, Any]:
    """The simulated source's ``duration`` and ``settle`` as composed (their defaults: ``SimulatedParams``)."""
    cfg = compose_case("case1")
    return {"duration": float(cfg.source.duration), "settle": float(cfg.source.settle)}


def run_cases(runs_dir: Path, *, repeats: int | None = None, curve_points: int | None = None, workers: int = 1,
              force: bool = False, case3: str = "case3", extra: Sequence[str] = ()) -> dict[str, Any]:
    """``run_study`` for Cases 1, 2, 3 and for Case 1 at the Case 3 angles.

    ``repeats`` and ``curve_points`` (``None``: the config's defaults) are overrides.

    Returns ``{"case1": StudyOutcome, "case2": …, "case3": …, "case1_at_case3": …}``.
    """
    from ..experiment.run.runner import run_study
    from ..model.cases import load_case

    common = [*([f"repeats={repeats}"] if repeats is not None else []), "progress=false", "tracking=none",
              f"workers={workers}", f"force={str(bool(force)).lower()}", "figures.per_angle=false", *extra]
    curve = [f"figures.curve_points={curve_points}"] if curve_points is not None else []
    out = {key: run_study(compose_case(case, common + curve, runs_dir=runs_dir))
           for key, case in (("case1", "case1"), ("case2", "case2"), ("case3", case3))}
    angles = ",".join(str(a) for a in load_case(case3)["angles_deg"])
    out["case1_at_case3"] = run_study(compose_case("case1", common + [f"case.angles_deg=[{angles}]",
                                                                       "figures.curve_points=0"], runs_dir=runs_dir))
    return out


def noise_free(model, theta0_deg: float, *, envelope: Mapping[str, Any] | None = None,
               analyzers: Sequence[str] | None = None, params: Mapping[str, Mapping[str, Any]] | None = None):
    """The noise-free record (until rest + settle, at most the source's duration) and its analysis.

    Returns ``(record, metrics)``, or ``(record, Analysis)`` when ``analyzers`` is given (the
    analyzers' arrays are then in ``Analysis.results``). The analyzers run through
    :class:`~tbexp.analyzers.pipeline.AnalysisPlan`, as in a study.
    """
    from ..analyzers.pipeline import DEFAULT_ANALYZERS, AnalysisPlan
    from ..model.simulate import simulate

    rec = simulate(model, theta0_deg, **simulated_defaults())
    ps = dict(params or {})
    if envelope:
        ps["envelope"] = {**ps.get("envelope", {}), **dict(envelope)}
    plan = AnalysisPlan.build(list(analyzers) if analyzers is not None else list(DEFAULT_ANALYZERS), ps)
    done = plan.run(rec, raise_errors=True)
    return rec, (done if analyzers is not None else done.metrics)
