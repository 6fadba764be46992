"""One Hydra job: validate, run the case, make its figures, log it to MLflow, log a summary (``tbexp`` logger)."""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any

from ...errors import MLflowError
from ...progress import stage
from ..config.hydra_context import hydra_job_dir, hydra_job_num, job_overrides, multirun, sweep_dir
from ..config.schema import FiguresConfig
from ..run.runner import StudyOutcome, run_study
from ..run.study import prepare, to_container

__all__ = ["run_job", "summary_text", "case_figures", "case_figure_data", "study_description", "sweep_info", "sweep_parent",
           "job_overrides"]

log = logging.getLogger("tbexp")


def sweep_info(runs_dir: str | Path, uri: str) -> dict:
    """What the multirun callback recorded for this job's store (sweep run id, swept keys); ``{}`` outside a sweep.

    Parameters
    ----------
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder.
    uri : str
        The job's tracking store.
    """
    try:
        d = sweep_dir()
        if d is None:
            return {}
        from ...tracking.store import read_sweep_info

        return read_sweep_info(runs_dir, uri, d)
    except Exception:  # pragma: no cover - never block a job on this
        return {}


def sweep_parent(runs_dir: str | Path, uri: str) -> str | None:
    """The sweep run id of this job's multirun on the store ``uri`` (never one of another store).

    Parameters
    ----------
    runs_dir, uri : str or pathlib.Path, str
        As in :func:`sweep_info`.
    """
    return sweep_info(runs_dir, uri).get("run_id")


def normalization(c: dict) -> float:
    """The configured normalisation of the product (``analyzers.params.tb_product.normalization``).

    Parameters
    ----------
    c : dict
        The resolved config.
    """
    from ...signal.product import PAPER_NORMALIZATION as NORMALIZATION

    params = (c.get("analyzers", {}).get("params") or {}).get("tb_product") or {}
    try:
        return float(params.get("normalization", NORMALIZATION))
    except (TypeError, ValueError):
        return NORMALIZATION


def case_figure_data(outcome: StudyOutcome) -> dict[str, dict[str, Any]]:
    """The case run's figures as plain data: ``{file name: keyword arguments of tb_energy_figure}``.

    Parameters
    ----------
    outcome : tbexp.experiment.run.runner.StudyOutcome
        The finished job.
    """
    from ..cache.results import results_table

    case = outcome.study.case
    return {f"fig4_{case}.png": {
        "cases": {case: {"rows": outcome.rows, "curve": results_table(outcome.curve),
                         "curve_measured": results_table(outcome.curve_measured)}},
        "title": f"{case}: T-B characteristics ({outcome.study.cfg['source'].get('name')}, "
                 f"{outcome.study.cfg.get('repeats')} repeats)",
        "normalization": normalization(outcome.study.cfg)}}


def case_figures(outcome: StudyOutcome, dpi: int = FiguresConfig.dpi) -> dict[str, bytes]:
    """The case run's figures as PNG bytes (Fig. 4 of this case, the model curve ideal and as measured).

    Parameters
    ----------
    outcome : tbexp.experiment.run.runner.StudyOutcome
        The finished job.
    dpi : int
        Resolution of the PNGs.
    """
    from .figure_process import draw_png

    return {name: draw_png("tb_energy", dpi, kw) for name, kw in case_figure_data(outcome).items()}


def study_description(c: dict) -> str:
    """The experiment's description (``mlflow.note.content``): what a study's runs are and how to compare them.

    Parameters
    ----------
    c : dict
        The resolved config (``study`` names the study).
    """
    return (
        f"tbexp study **{c.get('study', 'paper')}**: the time-bandwidth product Δt·Δω of a pendulum with a "
        "barrier and magnets (Cases 1–3), over a grid of release angles θ0, repeated tests per angle.\n\n"
        "Runs (tag `tbexp.kind`): `sweep` (a multirun: comparison.csv, fig4_comparison.png), `case` (one per "
        "Hydra job; Fig. 4 as step metrics `fig4/*`, step = input energy in µJ kg⁻¹ m⁻²), `angle` (per-angle mean/std/n; params "
        "case, θ0, input energy and the swept overrides), `band` (two per job: mean + std and mean − std, grouped by "
        "job for the mean and a ± std band), `series` (one per repeat over the grid), `test` (one per test, under "
        "its angle run).\n\n"
        "Fig. 4: the saved views (top right: \"Fig. 4: …\", \"angles: …\") that each sweep writes and prints a link to; "
        "against input energy on a log axis (Step = µJ kg⁻¹ m⁻²) and against θ0, one band per job. See docs/mlflow.md."
    )


def summary_text(outcome: StudyOutcome) -> str:
    """The job's table (θ0, input energy, Δω, Δt, normalised product, n, with units) and its failures by reason.

    Parameters
    ----------
    outcome : tbexp.experiment.run.runner.StudyOutcome
        The finished job.
    """
    norm = normalization(outcome.study.cfg)
    lines = [
        f"{outcome.study.case}: {len(outcome.results)} tests ({outcome.cached} cached, {len(outcome.failed)} failed)",
        f"{'θ0 (°)':>7} {'E_in (J/kg/m²)':>14} {'Δω (rad/s)':>17} {'Δt (s)':>15} {f'ΔtΔω/{norm:g}':>15} {'n':>3}",
    ]
    for r in outcome.rows:
        def ms(m, fmt, r=r):
            if f"{m}_mean" not in r:
                return "-"
            if r.get(f"{m}_n") == 1:  # one value has no spread: not ±0
                return f"{format(r[f'{m}_mean'], fmt)}±n/a"
            return f"{format(r[f'{m}_mean'], fmt)}±{format(r[f'{m}_std'], fmt)}"

        lines.append(
            f"{r['theta0_deg']:7.2f} {r.get('input_energy_mean', float('nan')):14.2e} {ms('bandwidth', '.4f'):>17} "
            f"{ms('storage_time', '.2f'):>15} {ms('tb_product_normalized', '.3f'):>15} {r.get('tb_product_normalized_n', 0):3d}"
        )
    lines += _more_metrics(outcome.rows)
    if outcome.failed:
        from ..cache.results import failure_summary

        lines.append(failure_summary(outcome.results))
    spent: dict[str, list[float]] = {}
    for res in outcome.results:
        for k, v in res.timings.items():
            if k.startswith("analyzer."):
                spent.setdefault(k.removeprefix("analyzer."), []).append(float(v))
    if spent:  # which analyzer is slow: mean seconds per test, slowest first
        top = sorted(((sum(v) / len(v), k) for k, v in spent.items()), reverse=True)[:6]
        lines.append("analyzers, s per test (slowest first): " + ", ".join(f"{k} {s:.3g}" for s, k in top))
    for what, curve in (("model curve", outcome.curve), ("model curve as measured", outcome.curve_measured)):
        bad = [r for r in curve if not r.ok]
        if bad:
            from ..cache.results import failure_summary

            lines.append(f"{what}: {len(bad)} of its {len(curve)} points failed (missing from Fig. 4): "
                         + failure_summary(curve).replace("\n", "; "))
    return "\n".join(lines)


#: The metrics of the default analysis (``analyzers=default``): the table above and the impacts.
DEFAULT_METRICS = frozenset({"input_energy", "bandwidth", "storage_time", "tb_product", "tb_product_normalized",
                             "envelope_peaks", "envelope_end", "n_impacts", "last_impact_time"})


def _more_metrics(rows) -> list[str]:
    """The per-angle means of the metrics beyond the default analysis (``analyzers=full``: wavelet,
    harmonics, eq. 4), and where they are logged; nothing for the default analysis."""
    names = sorted({k[:-5] for r in rows for k in r if k.endswith("_mean")} - DEFAULT_METRICS)
    if not names:
        return []
    width = max(len(n) for n in names)
    out = [f"{len(names)} more metrics, per-angle means (all in angles.csv; in MLflow as <metric>_mean/_std/_n "
           "on the angle runs, per test on the test runs):",
           f"{'θ0 (°)':>{width}} " + " ".join(f"{r['theta0_deg']:>10.2f}" for r in rows)]
    for n in names:
        out.append(f"{n:>{width}} " + " ".join(f"{r[f'{n}_mean']:>10.4g}" if f"{n}_mean" in r else f"{'-':>10}"
                                               for r in rows))
    return out


def run_job(cfg: Any) -> dict:
    """The body of the ``tbexp`` Hydra app: validate, run, log (one bulk write), summarise.

    Returns the job's outcome: ``tests``, ``failed`` (0 only when every test succeeded),
    ``failures`` (reason, count, first test ids), ``run_id``, ``rows``, ``timings``, ``cfg``.

    Parameters
    ----------
    cfg : omegaconf.DictConfig or dict
        The composed config of the job.
    """
    from ...errors import ConfigError
    from ..cache.locks import die_with_parent, in_worker_process, job_lock, sigterm_as_interrupt
    from .sweep import SWEEP_INVALID_ENV

    if os.environ.get(SWEEP_INVALID_ENV) and multirun():  # set by the multirun callback: a job is invalid
        raise ConfigError(os.environ[SWEEP_INVALID_ENV])
    t0 = time.perf_counter()
    started = time.time()
    show = bool(cfg.get("progress", True))
    if in_worker_process():
        die_with_parent()  # a joblib/loky worker: never compute and log on after the launcher died
    else:
        sigterm_as_interrupt()  # SIGTERM: like Ctrl-C (the pool is torn down, completed tests kept)
    with stage("prepare", "validating the job", enabled=show):
        study = prepare(cfg)  # validation and store checks: nothing runs before this passes
    c = study.cfg
    from ...tracking.mlflow_tracker import resolve_tracking_uri

    tcfg = c.get("tracking", {})
    store_id = resolve_tracking_uri(tcfg, study.runs_dir) if tcfg.get("enabled", True) else "no-tracking"
    with job_lock(study.runs_dir, store_id, study.job_key, wait=float(c["lock_wait"]),
                  label=f"{study.case} ({study.job_key[:12]})"):
        return _run_locked(cfg, study, t0, started, tcfg, store_id, show)


def _run_locked(cfg: Any, study, t0: float, started: float, tcfg: dict, store_id: str, show: bool) -> dict:
    from omegaconf import OmegaConf

    from ...tracking.mlflow_tracker import tracker_from_config
    from ..cache.locks import job_lock
    from ..cache.results import failure_groups
    from .joblog import JOB_FILE, job_log, job_summary, label_of, parse_overrides

    c = study.cfg
    with stage("store", "opening the MLflow store", enabled=show), \
            job_lock(study.runs_dir, store_id, "store-init", wait=600.0, label="MLflow store creation"):
        # processes that open a new SQLite store at once race on creating its tables: one at a time;
        # an unreachable store is an error before any test
        tracker = tracker_from_config(tcfg, study.runs_dir, description=study_description(c))
    sweep = sweep_info(study.runs_dir, tracker.uri) if tracker.enabled else {}
    parent, name_keys = sweep.get("run_id"), sweep.get("swept")
    overrides = job_overrides()
    force = bool(c.get("force"))
    run_id = tracker.find_job(study.job_key, parent, force=force) if tracker.enabled else None
    reused = run_id is not None
    fig_on = bool(c["figures"]["enabled"])
    dpi = int(c["figures"]["dpi"])
    t_prep = time.perf_counter()
    marks: dict[str, float] = {"fig_wait": 0.0}
    outcome = None
    stale = None  # a complete case run of this job whose outcome the rerun changed: replaced below
    if run_id is not None:  # reused
        from ...tracking import TAG_OUTCOME

        outcome = run_study(cfg, study=study)
        if tracker.get_tag(run_id, TAG_OUTCOME) != outcome.outcome_key:  # a retry, a new timeout: new outcome
            stale, run_id, reused = run_id, None, False
            log.info(f"tbexp: {study.case}: the outcome differs from MLflow run {stale} "
                     f"({len(outcome.failed)} of {len(outcome.results)} tests failed now): it is replaced")
    if reused or not tracker.enabled:
        outcome = outcome or run_study(cfg, study=study)
        marks["run"] = marks["fig"] = time.perf_counter()
    else:
        from ...tracking import TAG_JOB_KEY, TAG_KIND
        from ..cache.locks import in_worker_process
        from .figure_process import close_figure_process, figure_process

        name = label_of(study.case, parse_overrides(overrides), name_keys)
        if fig_on and not in_worker_process():
            # matplotlib's first figure, on the other core, during the tests; not in a launcher's worker
            # (joblib): the workers keep both cores busy, a helper only moved the figures' CPU time
            figure_process().start(dpi)
        from .scheduler import batch_job_tags

        with tracker.run(name, {TAG_KIND: "case", TAG_JOB_KEY: study.job_key, "case": study.case,
                                **batch_job_tags()},  # a SLURM job: its id and log files
                         parent=parent, start_time=started) as run:  # closed KILLED/FAILED on an interrupt/error
            try:
                outcome = outcome or run_study(cfg, study=study)
            except BaseException:
                close_figure_process(kill=True)  # Ctrl-C, SIGTERM, an error: no helper drawing on
                raise
            marks["run"] = time.perf_counter()
            pending = {n: figure_process().submit("tb_energy", dpi, **kw)
                       for n, kw in case_figure_data(outcome).items()} if fig_on else {}
            marks["fig"] = time.perf_counter()

            def late_figures() -> dict[str, bytes]:  # waited for as the case run's last artifacts
                pngs = {n: p.result() for n, p in pending.items()}
                marks["fig_wait"] = sum(p.waited for p in pending.values())
                for n, p in pending.items():
                    if p.error:
                        log.warning(f"tbexp: figure {n} of {study.case} failed ({p.error}); its runs are logged "
                                    "without it")
                        run.log(tags={f"tbexp.figure_error.{n}": p.error[:5000]})
                return {n: png for n, png in pngs.items() if png is not None}

            yaml_text = OmegaConf.to_yaml(cfg) if OmegaConf.is_config(cfg) else OmegaConf.to_yaml(OmegaConf.create(c))
            hd = hydra_job_dir()
            try:
                with stage("logging", f"logging {study.case} to MLflow", enabled=show):
                    jl = job_log(outcome, overrides=overrides, config_yaml=yaml_text, started=started,
                                 ended=time.time(), figures={}, hydra_dir=hd / ".hydra" if hd else None,
                                 log_tests=bool(tcfg.get("log_tests", True)), sweep_run=parent,
                                 extra_tags=study.plan.tags(), extra_params=study.plan.params_flat(),
                                 name_keys=name_keys)
                    run_id = tracker.log_job(jl, parent=parent, root_run_id=run.run_id, late_artifacts=late_figures)
                    if stale is not None:  # the new case run is complete: the old one becomes history
                        tracker.supersede(stale, run_id)
            except KeyboardInterrupt:
                close_figure_process(kill=True)
                raise
            except Exception as exc:
                raise MLflowError(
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
        # the parent's part of the figures: handing them over and waiting for them (inside log_job)
        "case_figures": marks["fig"] - marks["run"] + marks["fig_wait"],
        "logging": t_log - marks["fig"] - marks["fig_wait"],
        "total": t_log - t0,
    }
    log.info(summary_text(outcome))
    log.info("timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in timings.items()))
    if run_id:
        log.info(f"MLflow run {run_id} in {tracker.uri}" + (" (already logged: reused)" if reused else "")
                 + (f" (replaces run {stale}, kept deleted as history)" if stale else ""))
        if parent is None and show:  # a single job: its own views (a sweep's are printed at its end)
            from .joblog import print_views

            print_views(tracker, run_id, f"tags.`tbexp.case_run` = '{run_id}'",
                         label_of(study.case, parse_overrides(overrides), name_keys))
    return {"run_id": run_id, "rows": outcome.rows, "timings": timings, "tests": len(outcome.results),
            "failed": len(outcome.failed), "failures": failure_groups(outcome.results),
            "cfg": to_container(cfg) if not isinstance(cfg, dict) else cfg}
