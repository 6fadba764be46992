"""One Hydra job: validate, run the case, make its figures, log it to MLflow, log a summary (``tbexp`` logger)."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any

from ..errors import TrackingError
from ..progress import stage
from .runner import StudyOutcome, prepare, run_study, to_container

log = logging.getLogger("tbexp")

def sweep_parent(runs_dir: str | Path, uri: str) -> str | None:
    """The sweep run id of this job's multirun on the store ``uri`` (never one of another store)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return None
        hc = HydraConfig.get()
        if str(hc.mode) != "RunMode.MULTIRUN":
            return None
        d = Path(hc.sweep.dir)
        if not d.is_absolute():
            d = Path(hc.runtime.cwd) / d
        from ..tracking.store import read_sweep_state

        return read_sweep_state(runs_dir, uri, d)
    except Exception:  # pragma: no cover - never block a job on this
        return None


def _multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig

        return HydraConfig.initialized() and str(HydraConfig.get().mode) == "RunMode.MULTIRUN"
    except Exception:  # pragma: no cover
        return False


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
    if outcome.failed:
        from .results import failure_summary

        lines.append(failure_summary(outcome.results))
    return "\n".join(lines)


def run_job(cfg: Any) -> dict:
    """The body of the ``tbexp`` Hydra app.

    Returns the job's outcome: ``tests``, ``failed`` (0 only when every test succeeded),
    ``failures`` (reason, count, first test ids), ``run_id``, ``rows``, ``timings``, ``cfg``.
    """
    from ..errors import ConfigError
    from .locks import die_with_parent, in_worker_process, job_lock, sigterm_as_interrupt
    from .validate import SWEEP_INVALID_ENV

    if os.environ.get(SWEEP_INVALID_ENV) and _multirun():  # set by the multirun callback: a job is invalid
        raise ConfigError(os.environ[SWEEP_INVALID_ENV])
    t0 = time.perf_counter()
    show = bool(cfg.get("progress", True))
    if in_worker_process():
        die_with_parent()  # a joblib/loky worker: never compute and log on after the launcher died
    else:
        sigterm_as_interrupt()  # SIGTERM: like Ctrl-C (the pool is torn down, completed tests kept)
    with stage("prepare", "validating the job", enabled=show):
        study = prepare(cfg)  # validation and store checks: nothing runs before this passes
    c = study.cfg
    from ..tracking.mlflow_tracker import resolve_tracking_uri, tracker_from_config

    tcfg = c.get("tracking", {})
    store_id = resolve_tracking_uri(tcfg, study.runs_dir) if tcfg.get("enabled", True) else "no-tracking"
    with job_lock(study.runs_dir, store_id, study.job_key, wait=float(c.get("lock_wait") or 0.0),
                  label=f"{study.case} ({study.job_key[:12]})"):
        return _run_locked(cfg, study, t0, tcfg, store_id, tracker_from_config, show)


def _run_locked(cfg: Any, study, t0: float, tcfg: dict, store_id: str, tracker_from_config, show: bool) -> dict:
    from omegaconf import OmegaConf

    from .locks import job_lock
    from .results import failure_groups

    c = study.cfg
    with stage("store", "opening the MLflow store", enabled=show), \
            job_lock(study.runs_dir, store_id, "store-init", wait=600.0, label="MLflow store creation"):
        # processes that open a new SQLite store at once race on creating its tables: one at a time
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
            with stage("logging", f"logging {study.case} to MLflow", enabled=show):
                run_id = tracker.log_job(outcome, config_yaml=yaml_text, parent=sweep_parent(study.runs_dir, tracker.uri), figures=figs,
                                         log_tests=bool(tcfg.get("log_tests", True)), force=bool(c.get("force")),
                                         extra_tags={"tbexp.overrides": json.dumps(job_overrides()),
                                                     **study.plan.tags()},
                                         extra_params=study.plan.params_flat())
        except Exception as exc:
            raise TrackingError(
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
    log.info(summary_text(outcome))
    log.info("timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items()))
    if run_id:
        log.info(f"MLflow run {run_id} in {tracker.uri}")
    return {"run_id": run_id, "rows": outcome.rows, "timings": timings, "tests": len(outcome.results),
            "failed": len(outcome.failed), "failures": failure_groups(outcome.results),
            "cfg": to_container(cfg) if not isinstance(cfg, dict) else cfg}
