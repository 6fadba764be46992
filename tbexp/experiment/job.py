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
    return sweep_info().get("run_id")


def sweep_info() -> dict:
    """What the multirun callback wrote for the jobs (sweep run id, swept keys); ``{}`` outside a sweep."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if not HydraConfig.initialized():
            return {}
        hc = HydraConfig.get()
        if str(hc.mode) != "RunMode.MULTIRUN":
            return {}
        f = Path(hc.sweep.dir)
        if not f.is_absolute():
            f = Path(hc.runtime.cwd) / f
        f = f / SWEEP_FILE
        if f.is_file():
            return json.loads(f.read_text())
    except Exception:  # pragma: no cover - never block a job on this
        return {}
    return {}


def job_overrides() -> list[str]:
    """This job's command-line overrides (its coordinates in a sweep)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return [str(o) for o in HydraConfig.get().overrides.task]
    except Exception:  # pragma: no cover
        pass
    return []


def case_figures(outcome: StudyOutcome, dpi: int = 110) -> dict[str, bytes]:
    """The case run's figures as PNG bytes (Fig. 4 of this case)."""
    from ..tracking.mlflow_tracker import to_png
    from .results import results_table

    case = outcome.study.case
    from ..figures.tb import tb_energy_figure

    norm = _normalization(outcome.study.cfg)
    fig = tb_energy_figure(
        {case: {"rows": outcome.rows, "curve": results_table(outcome.curve)}},
        title=f"{case}: T-B characteristics ({outcome.study.cfg['source'].get('name')}, "
        f"{outcome.study.cfg.get('repeats')} repeats)", normalization=norm,
    )
    return {f"fig4_{case}.png": to_png(fig, dpi)}


def _normalization(c: dict) -> float:
    params = (c.get("analyzers", {}).get("params") or {}).get("tb_product") or {}
    try:
        return float(params.get("normalization", 1.75))
    except (TypeError, ValueError):
        return 1.75


def study_description(c: dict) -> str:
    """The experiment's description (``mlflow.note.content``): what a study's runs are and how to compare them."""
    return (
        f"tbexp study **{c.get('study', 'paper')}**: the time-bandwidth product Δt·Δω of a pendulum with a "
        "barrier and magnets (Cases 1–3), over a grid of release angles θ0, repeated tests per angle.\n\n"
        "Runs (tag `tbexp.kind`): `sweep` (a multirun: comparison.csv, fig4_comparison.png), `case` (one per "
        "Hydra job; Fig. 4 as step metrics `fig4/*`, step = θ0 in 0.01°), `angle` (per-angle mean/std/n; params "
        "case, θ0, input energy and the swept overrides), `series` (one per repeat over the grid: group by case "
        "for mean and min–max bands), `test` (one per test, under its angle run).\n\n"
        "Fig. 4 in the Chart view: filter `tags.`tbexp.kind` = 'series'`, group by `case`, x axis = metric "
        "`fig4/input_energy`. See docs/mlflow.md."
    )


def hydra_job_num() -> int:
    """This job's number in its sweep (0 outside a multirun)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return int(HydraConfig.get().job.num) if HydraConfig.initialized() else 0
    except Exception:  # pragma: no cover
        return 0


def hydra_job_dir() -> Path | None:
    """This Hydra job's output folder (None outside Hydra)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return Path(HydraConfig.get().runtime.output_dir)
    except Exception:  # pragma: no cover
        pass
    return None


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
    """The body of the ``tbexp`` Hydra app: validate, run, log (one bulk write), summarise."""
    from omegaconf import OmegaConf

    from ..tracking.base import sigterm_as_interrupt
    from ..tracking.mlflow_tracker import TrackingUnavailable, tracker_from_config
    from .joblog import JOB_FILE, job_log, job_summary, label_of, parse_overrides

    t0 = time.perf_counter()
    started = time.time()
    study = prepare(cfg)  # validation: nothing runs before this passes
    c = study.cfg
    tcfg = c.get("tracking", {})
    # an unreachable store is an error before any test
    tracker = tracker_from_config(tcfg, study.runs_dir, description=study_description(c))
    sweep = sweep_info()
    parent, name_keys = sweep.get("run_id"), sweep.get("swept")
    overrides = job_overrides()
    force = bool(c.get("force"))
    run_id = tracker.find_job(study.job_key, parent, force=force) if tracker.enabled else None
    reused = run_id is not None
    fig_on = bool(c.get("figures", {}).get("enabled", True))
    dpi = int(c.get("figures", {}).get("dpi", 110))
    t_prep = time.perf_counter()
    marks: dict[str, float] = {}
    with sigterm_as_interrupt():
        if reused or not tracker.enabled:
            outcome = run_study(cfg, study=study)
            marks["run"] = marks["fig"] = time.perf_counter()
        else:
            from ..tracking._mlflow import TAG_JOB_KEY, TAG_KIND

            name = label_of(study.case, parse_overrides(overrides), name_keys)
            with tracker.run(name, {TAG_KIND: "case", TAG_JOB_KEY: study.job_key, "case": study.case},
                             parent=parent, start_time=started) as run:
                outcome = run_study(cfg, study=study)
                marks["run"] = time.perf_counter()
                figs = case_figures(outcome, dpi) if fig_on else {}
                marks["fig"] = time.perf_counter()
                yaml_text = OmegaConf.to_yaml(cfg) if OmegaConf.is_config(cfg) else OmegaConf.to_yaml(OmegaConf.create(c))
                hd = hydra_job_dir()
                try:
                    jl = job_log(outcome, overrides=overrides, config_yaml=yaml_text, started=started, ended=time.time(),
                                 figures=figs, hydra_dir=hd / ".hydra" if hd else None,
                                 log_tests=bool(tcfg.get("log_tests", True)), sweep_run=parent,
                                 name_keys=name_keys)
                    run_id = tracker.log_job(jl, parent=parent, root_run_id=run.run_id)
                except Exception as exc:
                    raise TrackingUnavailable(
                        f"MLflow logging to {tracker.uri} failed ({type(exc).__name__}: {str(exc)[:500]}); "
                        f"every test is kept in {study.runs_dir / 'cache'}: rerun the same command to log them "
                        "without recomputing"
                    ) from exc
    t_log = time.perf_counter()
    hd = hydra_job_dir()
    if hd is not None and parent is not None:
        summary = job_summary(outcome, overrides=overrides, run_id=run_id, sweep_run=parent, name_keys=name_keys)
        summary["num"] = hydra_job_num()
        (hd / JOB_FILE).write_text(json.dumps(summary, default=str))
    timings = {
        "prepare": t_prep - t0,
        "tests": outcome.timings.get("tests", 0.0),
        "curve": outcome.timings.get("curve", 0.0),
        "sum_load": outcome.timings.get("sum_load", 0.0),
        "sum_analysis": outcome.timings.get("sum_analysis", 0.0),
        "sum_figures": outcome.timings.get("sum_figures", 0.0),
        "case_figures": marks["fig"] - marks["run"],
        "logging": t_log - marks["fig"],
        "total": t_log - t0,
    }
    print(summary_text(outcome))
    print("timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items()))
    if run_id:
        print(f"MLflow run {run_id} in {tracker.uri}" + (" (already logged: reused)" if reused else ""))
    return {"run_id": run_id, "rows": outcome.rows, "timings": timings, "failed": len(outcome.failed),
            "cfg": to_container(cfg) if not isinstance(cfg, dict) else cfg}
