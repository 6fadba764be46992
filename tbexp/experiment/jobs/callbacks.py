"""Hydra callback: prepare the MLflow store before parallel jobs, summarise after a multirun.

Parallel jobs that open a new SQLite store at once corrupt it; so the launching process
creates the store, the experiment and the sweep's parent run in ``on_multirun_start``, and
records the parent id (and the swept keys) for the jobs under ``runs_dir/sweeps``, keyed by
the store and the sweep folder (:func:`tbexp.tracking.store.write_sweep_state`); it also
validates every job's config first (nothing runs if one is invalid). Each job writes its
summary (per-angle rows, model curve, overrides) to ``tbexp_job.json`` in its Hydra folder;
``on_multirun_end`` builds the comparison across jobs from these local files (nothing is
downloaded back from MLflow) and logs it into the sweep run, unless an identical summary is
already there. A sweep interrupted before its end is closed KILLED at exit.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback

from .job import study_description
from .joblog import JOB_FILE, print_views

log = logging.getLogger("tbexp")


def _sweep_dir(config) -> Path:
    """The sweep folder from the sweep config (HydraConfig is not set in multirun callbacks)."""
    hc = config.hydra
    d = Path(hc.sweep.dir)
    return d if d.is_absolute() else Path(hc.runtime.cwd) / d


def sweep_key(config) -> str:
    """Hash of what determines a sweep: its overrides, the primary config and the code.

    Parameters
    ----------
    config : omegaconf.DictConfig
        The multirun's primary config (with its ``hydra`` node).
    """
    from omegaconf import OmegaConf

    from ..cache.fingerprint import code_version

    c = OmegaConf.to_container(config, resolve=False)
    assert isinstance(c, dict)  # a DictConfig's container is a dict
    c.pop("hydra", None)
    for k in ("progress", "workers", "force", "tracking"):
        c.pop(k, None)
    blob = json.dumps({"cfg": c, "overrides": sorted(config.hydra.overrides.task), "code": code_version()},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def swept_keys(overrides: list[str]) -> list[str]:
    """The keys a multirun sweeps (``case=case1,case2`` sweeps ``case``; ``x=[1,2]`` does not).

    Parameters
    ----------
    overrides : list of str
        The multirun's task overrides.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        return [o.key_or_group for o in OverridesParser.create().parse_overrides(list(overrides))
                if o.is_sweep_override()]
    except Exception:  # pragma: no cover - Hydra reports bad overrides itself
        return []


def _tracking(config):
    """The tracker of the sweep's (base) config (a NullTracker when tracking is disabled)."""
    from omegaconf import OmegaConf

    from ...tracking.mlflow_tracker import tracker_from_config
    from ...tracking.store import preflight
    from ..run.study import resolve_runs_dir

    node = OmegaConf.to_container(config.tracking, resolve=True)
    assert isinstance(node, dict)  # the tracking node is a mapping (the schema's TrackingConfig)
    tcfg = {str(k): v for k, v in node.items()}
    runs_dir = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
    preflight(runs_dir, tcfg)  # read-only runs_dir, a damaged mlflow.db: refused before any client is built
    return tracker_from_config(tcfg, runs_dir,
                               description=study_description({"study": config.get("study", "paper")}))


class TrackingCallback(Callback):
    def on_multirun_start(self, config, **kwargs) -> None:
        from ...errors import ConfigError
        from ..cache.locks import sigterm_as_interrupt
        from .sweep import SWEEP_INVALID_ENV, validate_sweep

        sigterm_as_interrupt()  # SIGTERM to the launcher: like Ctrl-C (its jobs' workers die with it)
        try:
            validate_sweep(config)  # every job's config, before the store and the sweep run exist
        except ConfigError as exc:
            # Hydra turns a callback's exception into a warning and runs the jobs anyway: the
            # first job raises this instead (nothing runs, nothing is logged)
            os.environ[SWEEP_INVALID_ENV] = str(exc)
            return
        os.environ.pop(SWEEP_INVALID_ENV, None)
        self._jobs_ended = False
        target = str(config.hydra.launcher.get("_target_", "")) if "launcher" in config.hydra else ""
        if "hydra_submitit_launcher" in target:  # its jobs die with the sweep (Ctrl-C, SIGTERM, an error)
            from omegaconf import OmegaConf

            from .scheduler import submitit_folder

            folder = submitit_folder(OmegaConf.select(config, "hydra.launcher.submitit_folder"), _sweep_dir(config))
            atexit.register(self._cancel_submitit_jobs, "slurm" if "Slurm" in target else "local", folder)
        tracker = _tracking(config)  # creates the store and the experiment once, here
        if not tracker.enabled:
            return
        from ...tracking import TAG_KIND, TAG_SWEEP_KEY

        overrides = sorted(config.hydra.overrides.task)
        key = sweep_key(config)
        # a rerun of the same sweep resumes its run (its jobs are found and reused: nothing is logged
        # twice); it is closed again at the end only if something changed
        from ...tracking.store import write_sweep_state
        from ..cache.locks import job_lock
        from ..run.study import resolve_runs_dir

        runs_dir = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
        # two identical sweeps started at once share one sweep run (found under this lock), so their
        # jobs share a parent and the job locks let each job be logged once
        with job_lock(runs_dir, tracker.uri, f"sweep-{key}", wait=600.0, label="sweep run creation"):
            run_id = None if config.get("force", False) else tracker.find_sweep(key)
            if run_id is None:
                run_id = tracker.start_run(
                    f"{config.get('study', '')}: "
                    f"{' '.join(o for o in overrides if o.split('=')[0] in swept_keys(overrides))}"[:240],
                    {TAG_KIND: "sweep", TAG_SWEEP_KEY: key, "overrides": " ".join(overrides)[:4900],
                     "seed": config.get("seed", 0)},
                )
        self._sweep_file = write_sweep_state(runs_dir, tracker.uri, _sweep_dir(config), run_id,
                                             extra={"swept": swept_keys(overrides)})
        self._tracker, self._run_id, self._closed = tracker, run_id, False
        atexit.register(self._close_killed)
        log.info("tbexp sweep run %s (%s)", run_id, tracker.uri)

    def _cancel_submitit_jobs(self, executor: str, folder: Path) -> None:
        """At exit without ``on_multirun_end``: cancel the sweep's SLURM jobs / stop its local ones."""
        if getattr(self, "_jobs_ended", True):
            return
        from .scheduler import cancel_submitit_jobs

        try:
            which = cancel_submitit_jobs(executor, folder)
        except Exception as exc:  # pragma: no cover - never hide why the sweep stopped
            log.warning("tbexp: could not cancel the sweep's submitit jobs: %s: %s", type(exc).__name__, exc)
            return
        if which:
            log.warning("tbexp: sweep interrupted: %s submitit job(s) %s", "cancelled SLURM" if executor == "slurm"
                        else "stopped local", " ".join(which))

    def _close_killed(self) -> None:
        """At exit without ``on_multirun_end`` (Ctrl-C, SIGTERM, a failing job): KILLED, not RUNNING."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(Exception):  # the store is gone
                self._tracker.finish(self._run_id, "KILLED")

    def on_multirun_end(self, config, **kwargs) -> None:
        self._jobs_ended = True  # every job returned: nothing to cancel at exit
        if getattr(self, "_sweep_file", None) is None:
            return
        tracker, run_id = self._tracker, self._run_id
        try:
            n = summarize_sweep(tracker, run_id, _sweep_dir(config))
            if tracker.get_status(run_id) != "FINISHED":
                tracker.finish(run_id)
            self._closed = True
            line = f"tbexp: sweep summary of {n} job(s) in MLflow run {run_id} ({tracker.uri})"
            print(line)
            _sweep_logged(tracker, line)
            from ..cache.memo import SWEEP_END

            # printed again by a rerun that the memo answers
            SWEEP_END.setdefault("lines", []).extend(
                print_views(tracker, run_id, f"tags.`tbexp.sweep_run` = '{run_id}'", _sweep_label(config)))
        except BaseException as exc:
            log.error("tbexp: sweep summary failed: %s: %s", type(exc).__name__, exc)
            self._closed = True
            tracker.finish(run_id, "FAILED" if isinstance(exc, Exception) else "KILLED")
            raise


def _sweep_label(config) -> str:
    """``<study>: <swept overrides>``, the sweep run's name."""
    overrides = sorted(config.hydra.overrides.task)
    keys = swept_keys(overrides)
    return f"{config.get('study', '')}: {' '.join(o for o in overrides if o.split('=')[0] in keys)}"[:240]


def _sweep_logged(tracker, line: str) -> None:
    """Tell the rerun memo (:mod:`tbexp.experiment.cache.memo`) that the sweep summary is logged, and where."""
    import sqlite3

    from ..cache.memo import SWEEP_END

    artifacts = None
    if tracker.uri.startswith("sqlite:///"):  # read-only, without importing MLflow (a cached rerun does not)
        try:
            con = sqlite3.connect(f"file:{tracker.uri[len('sqlite:///'):]}?mode=ro", uri=True, timeout=2.0)
            try:
                rows = con.execute("SELECT artifact_location FROM experiments WHERE experiment_id = ?",
                                   (int(tracker.experiment_id),)).fetchall()
            finally:
                con.close()
            artifacts = str(rows[0][0]) if rows else None
        except (sqlite3.Error, ValueError):  # no memo then
            pass
    SWEEP_END.update(ok=True, uri=tracker.uri, artifacts=artifacts, lines=[line])


def read_jobs(sweep_dir: Path, sweep_run: str | None) -> list[dict[str, Any]]:
    """The job summaries (``tbexp_job.json``) of one sweep, in job order.

    Parameters
    ----------
    sweep_dir : pathlib.Path
        The Hydra sweep folder.
    sweep_run : str or None
        Keep only the jobs of this sweep run (``None``: every job).
    """
    jobs = []
    for f in sweep_dir.rglob(JOB_FILE):
        try:
            j = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if sweep_run is None or j.get("sweep_run") == sweep_run:
            jobs.append(j)
    return sorted(jobs, key=lambda j: (j.get("num", 0), j["label"]))


def sweep_tables(jobs: list[dict[str, Any]]) -> tuple[dict[str, dict], list[dict]]:
    """``({label: {"rows", "curve"}}, comparison table)`` of the jobs of a sweep.

    Parameters
    ----------
    jobs : list of dict
        The job summaries (:func:`read_jobs`).
    """
    cases: dict[str, dict] = {}
    table: list[dict] = []
    for j in jobs:
        label = j["label"]
        while label in cases:
            label += "'"
        cases[label] = {"rows": j["rows"], "curve": j["curve"]}
        for r in j["rows"]:
            table.append({"label": label, "run_id": j.get("run_id"), **j["overrides"], **r})
    return cases, table


def summarize_sweep(tracker, sweep_run_id: str, sweep_dir: Path) -> int:
    """Log the comparison across the sweep's jobs (from their local summaries); the number of jobs.

    Logs ``comparison.csv`` (every angle of every job, with the job's overrides as columns),
    ``fig4_comparison.png`` (all jobs on shared axes, up to 8) and, when numeric parameters
    were swept, ``landscape_<parameter>.png`` (the design-space T-B landscape). Nothing is
    logged when the same summary is already on the sweep run.

    Parameters
    ----------
    tracker : tbexp.tracking.base.Tracker
        The sweep's tracker.
    sweep_run_id : str
        The sweep run.
    sweep_dir : pathlib.Path
        The Hydra sweep folder.
    """
    from ...tracking import TAG_SUMMARY
    from ...tracking.base import csv_text

    jobs = read_jobs(sweep_dir, sweep_run_id)
    if not jobs:
        return 0
    cases, table = sweep_tables(jobs)
    summary_key = hashlib.sha256(json.dumps(table, sort_keys=True, default=str).encode()).hexdigest()[:32]
    if tracker.get_tag(sweep_run_id, TAG_SUMMARY) == summary_key:
        return len(jobs)  # a rerun that changed nothing: the summary is already there
    artifacts: dict[str, Any] = {"comparison.csv": csv_text(table)}
    if len(cases) <= 8:
        from ..config.schema import FiguresConfig
        from .figure_process import figure_process

        # drawn by the jobs' figure process when this process has one (warm), else here
        artifacts["fig4_comparison.png"] = figure_process().submit(
            "tb_energy", getattr(tracker, "dpi", FiguresConfig.dpi), cases=cases,
            title="T-B characteristics across the sweep (mean ± std of the repeats; model curves)").png
    overrides = [j["overrides"] for j in jobs]
    keys = sorted({k for o in overrides for k in o})
    swept = [k for k in keys if len({o.get(k) for o in overrides}) > 1 and all(isinstance(o.get(k), float)
                                                                              for o in overrides)]
    for k in swept:
        others = [o for o in keys if o != k and len({j.get(o) for j in overrides}) > 1]
        fixed = {}
        for o in others:
            vals = sorted({j.get(o) for j in overrides}, key=lambda v: (isinstance(v, str), v))
            fixed[o] = vals[len(vals) // 2]
        pts = [r for r in table if all(r.get(o) == v for o, v in fixed.items())]
        if pts:
            def land(pts=pts, k=k, fixed=fixed):
                from ...figures.landscape import tb_landscape_figure

                return tb_landscape_figure(pts, k, fixed=fixed)

            artifacts[f"landscape_{k.replace('.', '_')}.png"] = land
    tracker.log_artifacts(sweep_run_id, artifacts)
    tracker.log(sweep_run_id, tags={TAG_SUMMARY: summary_key})
    return len(jobs)
