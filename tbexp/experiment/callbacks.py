"""Hydra callback: prepare the MLflow store before parallel jobs, summarise after a multirun.

Parallel jobs that open a new SQLite store at once race on creating its tables; so
the launching process creates the store, the experiment and the sweep's parent run in
``on_multirun_start``, and writes the parent id to ``<sweep dir>/tbexp_sweep.json``
for the jobs. ``on_multirun_end`` reads the case runs back from MLflow and logs the
comparison across cases (Fig. 4 on shared axes and its table) into the sweep run.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

from ..tracking.mlflow_tracker import TAG_SWEEP_KEY
from .job import SWEEP_FILE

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


def _tracking(config) -> tuple[Any, Any] | tuple[None, None]:
    from omegaconf import OmegaConf

    from ..tracking.mlflow_tracker import Tracker, resolve_tracking_uri
    from .runner import resolve_runs_dir

    c = OmegaConf.to_container(config, resolve=False)
    c.pop("hydra", None)
    tcfg = OmegaConf.to_container(config.tracking, resolve=True)
    if not tcfg.get("enabled", True):
        return None, None
    runs_dir = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
    uri = resolve_tracking_uri(tcfg, runs_dir)
    return Tracker(uri, tcfg.get("experiment", "tbexp"), runs_dir, batch_size=tcfg.get("batch_size", 900)), runs_dir


class TrackingCallback(Callback):
    def on_multirun_start(self, config, **kwargs) -> None:
        tracker, _ = _tracking(config)  # creates the store and the experiment once, here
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
        d = _sweep_dir(config)
        d.mkdir(parents=True, exist_ok=True)
        self._sweep_file = d / SWEEP_FILE
        self._tracker = tracker
        self._sweep_file.write_text(json.dumps({"run_id": run_id, "uri": tracker.uri}))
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


def summarize_sweep(tracker, sweep_run_id: str) -> int:
    """Read the sweep's case runs back from MLflow and log the comparison; number of cases."""
    from ..figures.tb import tb_energy_figure
    from ..tracking.mlflow_tracker import _csv, read_csv_text

    cases: dict[str, dict] = {}
    table = []
    for run in sorted(tracker.children(sweep_run_id, "case"), key=lambda r: r.info.start_time):
        name = run.data.tags.get("case", run.info.run_name)
        label = name
        k = 2
        while label in cases:  # the same case swept over a parameter: keep each
            label = f"{name} #{k}"
            k += 1
        rows = read_csv_text(tracker.read_text(run.info.run_id, "angles.csv"))
        try:
            curve = read_csv_text(tracker.read_text(run.info.run_id, "curve.csv"))
        except Exception:
            curve = []
        cases[label] = {"rows": rows, "curve": curve}
        for r in rows:
            table.append({"label": label, "run_id": run.info.run_id, **r})
    if not cases:
        return 0
    fig = tb_energy_figure(cases, title="T-B characteristics across cases (mean ± std of the repeats; model curves)")
    tracker.log_figure(sweep_run_id, fig, "fig4_comparison.png")
    tracker.log_text(sweep_run_id, _csv(table), "comparison.csv")
    return len(cases)
