"""Hydra callback: prepare the MLflow store before parallel jobs, summarise after a multirun.

Parallel jobs that open a new SQLite store at once race on creating its tables; so
the launching process creates the store, the experiment and the sweep's parent run in
``on_multirun_start``, and records the parent id for the jobs under ``runs_dir/sweeps``,
keyed by the store and the sweep folder (:func:`tbexp.tracking.store.write_sweep_state`). ``on_multirun_end`` reads the case runs back from MLflow and logs the
comparison across cases (Fig. 4 on shared axes and its table) into the sweep run.
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

from ..tracking.mlflow_tracker import TAG_SWEEP_KEY

log = logging.getLogger("tbexp")


def _sweep_dir(config) -> Path:
    """The sweep folder from the sweep config (HydraConfig is not set in multirun callbacks)."""
    hc = config.hydra
    d = Path(hc.sweep.dir)
    return d if d.is_absolute() else Path(hc.runtime.cwd) / d


def sweep_key(config) -> str:
    """Hash of what determines a sweep: its overrides, the primary config and the code."""
    import hashlib

    from omegaconf import OmegaConf

    from .runner import code_version

    c = OmegaConf.to_container(config, resolve=False)
    c.pop("hydra", None)
    for k in ("progress", "workers", "force", "tracking"):
        c.pop(k, None)
    blob = json.dumps({"cfg": c, "overrides": sorted(config.hydra.overrides.task), "code": code_version()},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def _tracking(config):
    """The tracker of the sweep's (base) config, or None when tracking is disabled."""
    from omegaconf import OmegaConf

    from ..tracking.mlflow_tracker import tracker_from_config
    from ..tracking.store import preflight
    from .runner import resolve_runs_dir

    tcfg = OmegaConf.to_container(config.tracking, resolve=True)
    runs_dir = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
    preflight(runs_dir, tcfg)  # read-only runs_dir, a damaged mlflow.db: refused before any client is built
    return tracker_from_config(tcfg, runs_dir)


class TrackingCallback(Callback):
    def on_multirun_start(self, config, **kwargs) -> None:
        from .locks import sigterm_as_interrupt

        sigterm_as_interrupt()  # SIGTERM to the launcher: like Ctrl-C (its jobs' workers die with it)
        from ..errors import ConfigError
        from .validate import SWEEP_INVALID_ENV, validate_sweep

        try:
            validate_sweep(config)  # every job's config, before the store and the sweep run exist
        except ConfigError as exc:
            # Hydra turns a callback's exception into a warning and runs the jobs anyway: the
            # first job raises this instead (nothing runs, nothing is logged)
            os.environ[SWEEP_INVALID_ENV] = str(exc)
            return
        os.environ.pop(SWEEP_INVALID_ENV, None)
        tracker = _tracking(config)  # creates the store and the experiment once, here
        if tracker is None:
            return
        from ..tracking.mlflow_tracker import TAG_KIND, git_commit

        overrides = sorted(config.hydra.overrides.task)
        key = sweep_key(config)
        old = [r for r in tracker.find_sweep(key) if r.info.lifecycle_stage == "active"]
        if old and not config.get("force", False):
            run_id = old[0].info.run_id  # a rerun of the same sweep: resume it, log nothing twice
            tracker.reopen(run_id)
        else:
            run_id = tracker.start_run(
                f"sweep {config.get('study', '')}",
                {TAG_KIND: "sweep", TAG_SWEEP_KEY: key, "overrides": " ".join(overrides)[:4900],
                 "git_commit": git_commit(), "seed": config.get("seed", 0)},
            )
        from ..tracking.store import write_sweep_state
        from .runner import resolve_runs_dir

        runs_dir = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
        self._sweep_file = write_sweep_state(runs_dir, tracker.uri, _sweep_dir(config), run_id)
        self._tracker = tracker
        log.info("tbexp sweep run %s (%s)", run_id, tracker.uri)

    def on_multirun_end(self, config, **kwargs) -> None:
        f = getattr(self, "_sweep_file", None)
        if f is None or not f.is_file():
            return
        info = json.loads(f.read_text())
        tracker = self._tracker
        try:
            n = summarize_sweep(tracker, info["run_id"])
            tracker.finish(info["run_id"])
            print(f"tbexp: sweep summary of {n} case run(s) logged to MLflow run {info['run_id']} ({tracker.uri})")
        except Exception as exc:
            log.error("tbexp: sweep summary failed: %s: %s", type(exc).__name__, exc)
            tracker.finish(info["run_id"], "FAILED")
            raise


def _parse_overrides(text: str | None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in json.loads(text or "[]"):
        if "=" not in item:
            continue
        k, v = item.split("=", 1)
        k = k.lstrip("+~")
        try:
            out[k] = float(v)
        except ValueError:
            out[k] = v
    return out


def summarize_sweep(tracker, sweep_run_id: str) -> int:
    """Read the sweep's case runs back from MLflow and log the comparison; number of jobs.

    Logs ``comparison.csv`` (every angle of every job, with the job's overrides as columns),
    ``fig4_comparison.png`` (all jobs on shared axes, up to 8) and, when numeric parameters
    were swept, ``landscape_<parameter>.png`` (the design-space T-B landscape).
    """
    from ..figures.landscape import tb_landscape_figure
    from ..figures.tb import tb_energy_figure
    from ..tracking.mlflow_tracker import _csv, read_csv_text

    cases: dict[str, dict] = {}
    table: list[dict] = []
    jobs: list[dict] = []
    for run in sorted(tracker.children(sweep_run_id, "case"), key=lambda r: r.info.start_time):
        name = run.data.tags.get("case", run.info.run_name)
        ov = _parse_overrides(run.data.tags.get("tbexp.overrides"))
        params = {k: v for k, v in ov.items() if k != "case"}
        label = name + ("" if not params else " " + ", ".join(f"{k.split('.')[-1]}={v:g}" if isinstance(v, float)
                                                               else f"{k.split('.')[-1]}={v}" for k, v in params.items()))
        while label in cases:
            label += "'"
        rows = read_csv_text(tracker.read_text(run.info.run_id, "angles.csv"))
        try:
            curve = read_csv_text(tracker.read_text(run.info.run_id, "curve.csv"))
        except Exception:
            curve = []
        cases[label] = {"rows": rows, "curve": curve}
        jobs.append(ov)
        for r in rows:
            table.append({"label": label, "run_id": run.info.run_id, **ov, **r})
    if not cases:
        return 0
    from ..tracking.mlflow_tracker import TAG_SUMMARY

    done = "|".join(sorted(r["run_id"] for r in table)) if table else ""
    import hashlib

    summary_key = hashlib.sha256(done.encode()).hexdigest()[:32]
    sweep = tracker.client.get_run(sweep_run_id)
    if sweep.data.tags.get(TAG_SUMMARY) == summary_key:
        return len(cases)  # a rerun that changed nothing: the summary is already there
    if len(cases) <= 8:
        fig = tb_energy_figure(cases, title="T-B characteristics across the sweep (mean ± std of the repeats; model curves)")
        tracker.log_figure(sweep_run_id, fig, "fig4_comparison.png")
    tracker.log_text(sweep_run_id, _csv(table), "comparison.csv")
    keys = sorted({k for j in jobs for k in j})
    swept = [k for k in keys if len({j.get(k) for j in jobs}) > 1 and all(isinstance(j.get(k), float) for j in jobs)]
    for k in swept:
        others = [o for o in keys if o != k and len({j.get(o) for j in jobs}) > 1]
        fixed = {}
        for o in others:
            vals = sorted({j.get(o) for j in jobs}, key=lambda v: (isinstance(v, str), v))
            fixed[o] = vals[len(vals) // 2]
        pts = [r for r in table if all(r.get(o) == v for o, v in fixed.items())]
        if pts:
            tracker.log_figure(sweep_run_id, tb_landscape_figure(pts, k, fixed=fixed),
                               f"landscape_{k.replace('.', '_')}.png")
    tracker.log(sweep_run_id, tags={TAG_SUMMARY: summary_key})
    return len(cases)
