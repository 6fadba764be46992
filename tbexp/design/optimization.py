"""Reporting an Optuna design study: text summary, figures and MLflow logging.

The trials themselves are tbexp jobs: each is an MLflow run under the sweep's run (its
parameters, ``angles.csv``, metric ``objective``, tag ``optuna.trial``). At the end of the
study the sweeper logs into the sweep run: ``optuna_trials.csv`` (every trial),
``optuna_history.png`` and ``optuna_importances.png`` (optuna.visualization.matplotlib), and
``best_trials_tb.png`` (the T-B curves of the best trials, read back from their runs).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from ..tracking.artifacts import FIGURE_DPI

log = logging.getLogger("tbexp")

__all__ = ["best_trials", "study_summary", "study_figures", "log_study"]


def best_trials(study, k: int = 5) -> list:
    """The ``k`` best completed trials (single objective), or the Pareto front (several)."""
    from optuna.trial import TrialState

    done = list(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    if len(study.directions) > 1:
        return sorted(study.best_trials, key=lambda t: t.number)
    sign = -1.0 if study.direction.name == "MAXIMIZE" else 1.0
    return sorted(done, key=lambda t: sign * t.value)[:k]


def study_summary(study) -> str:
    from optuna.trial import TrialState

    states: dict[str, int] = {}
    for t in study.get_trials(deepcopy=False):
        states[t.state.name] = states.get(t.state.name, 0) + 1
    lines = [f"optuna study {study.study_name}: " + ", ".join(f"{n} {s}" for s, n in sorted(states.items()))]
    best = best_trials(study)
    if not best:
        return lines[0] + " (no completed trial)"
    dirs = [d.name.lower() for d in study.directions]
    lines.append(("best trials" if len(dirs) == 1 else "Pareto front") + f" ({', '.join(dirs)}):")
    for t in best:
        vals = ", ".join(f"{v:.6g}" for v in t.values)
        lines.append(f"  #{t.number}: {vals}  " + " ".join(f"{k}={v:.5g}" if isinstance(v, float) else f"{k}={v}"
                                                          for k, v in t.params.items()))
    n_done = sum(1 for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    lines.append(f"{n_done} completed trial(s)")
    return "\n".join(lines)


def study_figures(study) -> dict[str, Any]:
    """Matplotlib figures of the study: optimisation history and parameter importances."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import warnings

    from optuna.visualization import matplotlib as ovm

    figs: dict[str, Any] = {}
    n_obj = len(study.directions)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # optuna's ExperimentalWarning
        for i in range(n_obj):
            target = None if n_obj == 1 else (lambda t, i=i: t.values[i])
            name = "" if n_obj == 1 else f"_{i}"
            try:
                ax = ovm.plot_optimization_history(study, target=target, target_name=f"objective{name}")
                figs[f"optuna_history{name}.png"] = ax.figure
            except Exception as exc:  # too few trials, etc.
                log.warning("optuna history figure: %s", exc)
            try:
                ax = ovm.plot_param_importances(study, target=target, target_name=f"objective{name}")
                figs[f"optuna_importances{name}.png"] = ax.figure
            except Exception as exc:
                log.warning("optuna importances figure: %s", exc)
        if n_obj == 2:
            try:
                ax = ovm.plot_pareto_front(study)
                figs["optuna_pareto.png"] = ax.figure
            except Exception as exc:
                log.warning("optuna Pareto figure: %s", exc)
    for f in figs.values():
        f.set_size_inches(8, 5)
        f.tight_layout()
    return figs


def _sweep_run(runs_dir: Path, uri: str, sweep_dir: Path) -> str | None:
    from ..tracking.store import read_sweep_state

    return read_sweep_state(runs_dir, uri, sweep_dir)


def log_study(study, config, *, sweep_dir: Path, top_k: int = 5) -> None:
    """Log the study's table and figures into the sweep's MLflow run (when tracking is on)."""
    import matplotlib.pyplot as plt
    from omegaconf import OmegaConf

    from ..experiment.run.study import resolve_runs_dir
    from ..tracking.base import csv_text as _csv
    from ..tracking.mlflow_tracker import MlflowTracker, read_csv_text, tracker_from_config

    container = OmegaConf.to_container(config.tracking, resolve=True)
    if not isinstance(container, dict):
        raise TypeError(f"the sweep's tracking config is not a mapping: {container!r}")
    tcfg = {str(k): v for k, v in container.items()}
    runs_dir = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
    on = tracker_from_config(tcfg, runs_dir)
    tracker = on if isinstance(on, MlflowTracker) else None  # None: tracking is off
    run_id = _sweep_run(runs_dir, tracker.uri, sweep_dir) if tracker is not None else None
    if run_id is None:
        tracker = None
    figs = study_figures(study)
    best = best_trials(study, top_k)
    rows = []
    for t in study.get_trials(deepcopy=False):
        row = {"number": t.number, "state": t.state.name, **{f"params.{k}": v for k, v in t.params.items()}}
        for i, v in enumerate(t.values or []):
            row["objective" if i == 0 else f"objective_{i}"] = v
        row.update({k: v for k, v in t.user_attrs.items() if isinstance(v, (int, float, str, bool))})
        rows.append(row)
    if tracker is None or run_id is None:
        for name, fig in figs.items():
            fig.savefig(sweep_dir / name, dpi=FIGURE_DPI)
            plt.close(fig)
        return
    by_trial = {}
    for run in tracker.children(run_id, "case"):
        tr = run.data.tags.get("optuna.trial")
        if tr is not None and run.data.tags.get("optuna.study") == study.study_name:
            by_trial[int(tr)] = run.info.run_id
    cases = {}
    for t in best:
        rid = by_trial.get(t.number)
        if rid is None:
            continue
        try:
            rows_t = read_csv_text(tracker.read_text(rid, "angles.csv"))
        except Exception as exc:
            log.warning("trial %d: no angles.csv in run %s (%s)", t.number, rid, exc)
            continue
        cases[f"trial {t.number}: " + ", ".join(f"{v:.4g}" for v in t.values)] = {"rows": rows_t, "curve": []}
    if cases:
        from ..figures.tb import tb_energy_figure

        figs["best_trials_tb.png"] = tb_energy_figure(cases, title=f"{study.study_name}: T-B characteristics of the best trials")
    best_metric = {f"best_objective{'' if i == 0 else f'_{i}'}": v for i, v in enumerate(best[0].values)} if best else {}
    tracker.log(run_id, metrics={**best_metric, "optuna_trials": len(rows)},
                tags={"optuna.study": study.study_name, "optuna.best_trials": ",".join(str(t.number) for t in best)})
    tracker.log_text(run_id, _csv(rows), "optuna_trials.csv")
    for name, fig in figs.items():
        tracker.log_figure(run_id, fig, name)
        plt.close(fig)
