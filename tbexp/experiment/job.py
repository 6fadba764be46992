"""One Hydra job: validate, run the case, make its figures, log it to MLflow, print a summary."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

from .runner import StudyOutcome, prepare, run_study, to_container

log = logging.getLogger("tbexp")

SWEEP_FILE = "tbexp_sweep.json"


def sweep_parent() -> str | None:
    """The sweep run id written by the multirun callback, when this job is part of a sweep."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hc = HydraConfig.get()
        if str(hc.mode) != "RunMode.MULTIRUN":
            return None
        f = Path(hc.sweep.dir)
        if not f.is_absolute():
            f = Path(hc.runtime.cwd) / f
        f = f / SWEEP_FILE
        if f.is_file():
            return json.loads(f.read_text()).get("run_id")
    except Exception:  # pragma: no cover - never block a job on this
        return None
    return None


def job_overrides() -> list[str]:
    """This job's command-line overrides (its coordinates in a sweep)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return [str(o) for o in HydraConfig.get().overrides.task]
    except Exception:  # pragma: no cover
        pass
    return []


def case_figures(outcome: StudyOutcome) -> dict[str, Any]:
    """Figure factories of the case run (built only when the run is logged)."""
    from .results import results_table

    case = outcome.study.case

    def fig4():
        from ..figures.tb import tb_energy_figure

        return tb_energy_figure(
            {case: {"rows": outcome.rows, "curve": results_table(outcome.curve),
                    "curve_measured": results_table(outcome.curve_measured)}},
            title=f"{case}: T-B characteristics ({outcome.study.cfg['source'].get('name')}, "
            f"{outcome.study.cfg.get('repeats')} repeats)",
        )

    return {f"fig4_{case}.png": fig4}


def summary_text(outcome: StudyOutcome) -> str:
    lines = [
        f"{outcome.study.case}: {len(outcome.results)} tests ({outcome.cached} cached, {len(outcome.failed)} failed)",
        f"{'θ0 (°)':>7} {'E_in':>9} {'Δω (rad/s)':>17} {'Δt (s)':>15} {'ΔtΔω/1.75':>15} {'n':>3}",
    ]
    for r in outcome.rows:
        def ms(m, fmt):
            if f"{m}_mean" not in r:
                return "-"
            return f"{format(r[f'{m}_mean'], fmt)}±{format(r[f'{m}_std'], fmt)}"

        lines.append(
            f"{r['theta0_deg']:7.2f} {r.get('input_energy_mean', float('nan')):9.2e} {ms('bandwidth', '.4f'):>17} "
            f"{ms('storage_time', '.2f'):>15} {ms('tb_product_normalized', '.3f'):>15} {r.get('tb_product_normalized_n', 0):3d}"
        )
    for r in outcome.failed[:10]:
        lines.append(f"  FAILED {r.test_id}: " + "; ".join(f"{k}: {v}" for k, v in r.errors.items()))
    if len(outcome.failed) > 10:
        lines.append(f"  … and {len(outcome.failed) - 10} more failed tests (see tests.csv in MLflow)")
    return "\n".join(lines)


def run_job(cfg: Any) -> dict:
    """The body of the ``tbexp`` Hydra app."""
    from omegaconf import OmegaConf

    t0 = time.perf_counter()
    study = prepare(cfg)  # validation: nothing runs before this passes
    c = study.cfg
    from ..tracking.mlflow_tracker import tracker_from_config

    tcfg = c.get("tracking", {})
    tracker = tracker_from_config(tcfg, study.runs_dir)  # unreachable store: an error before any test
    t_prep = time.perf_counter()
    outcome = run_study(cfg, study=study)
    t_run = time.perf_counter()
    figs = case_figures(outcome) if c.get("figures", {}).get("enabled", True) else {}
    t_fig = time.perf_counter()
    run_id = None
    if tracker is not None:
        yaml_text = OmegaConf.to_yaml(cfg) if OmegaConf.is_config(cfg) else OmegaConf.to_yaml(OmegaConf.create(c))
        try:
            run_id = tracker.log_job(outcome, config_yaml=yaml_text, parent=sweep_parent(), figures=figs,
                                     log_tests=bool(tcfg.get("log_tests", True)), force=bool(c.get("force")),
                                     extra_tags={"tbexp.overrides": json.dumps(job_overrides())})
        except Exception as exc:
            from ..tracking.mlflow_tracker import TrackingUnavailable

            raise TrackingUnavailable(
                f"MLflow logging to {tracker.uri} failed ({type(exc).__name__}: {str(exc)[:500]}); "
                f"every test is kept in {study.runs_dir / 'cache'}: rerun the same command to log them "
                "without recomputing"
            ) from exc
    t_log = time.perf_counter()
    timings = {
        "prepare": t_prep - t0,
        "tests": outcome.timings.get("tests", 0.0),
        "curve": outcome.timings.get("curve", 0.0),
        "sum_load": outcome.timings.get("sum_load", 0.0),
        "sum_analysis": outcome.timings.get("sum_analysis", 0.0),
        "sum_figures": outcome.timings.get("sum_figures", 0.0),
        "case_figures": t_fig - t_run,
        "logging": t_log - t_fig,
        "total": t_log - t0,
    }
    print(summary_text(outcome))
    print("timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items()))
    if run_id:
        print(f"MLflow run {run_id} in {tracker.uri}")
    return {"run_id": run_id, "rows": outcome.rows, "timings": timings, "failed": len(outcome.failed),
            "cfg": to_container(cfg) if not isinstance(cfg, dict) else cfg}
