"""``tbexp store check|rebuild``: the stores of a study checked, or its MLflow store rebuilt from the result cache.

The checks themselves are in :mod:`tbexp.tracking.store`; rebuilding relogs every job
recorded in the result cache (``cache/jobs/``) through the tracker, so it lives here,
above both.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from ...errors import StoreError
from ...tracking.store import check_sqlite_store, sqlite_path

__all__ = ["main"]


# --- tbexp store check | rebuild ------------------------------------------------------------------
def _check(runs: Path, uri: str | None) -> int:
    from ...experiment.cache.results import ResultStore
    from ...tracking.mlflow_tracker import default_tracking_uri

    uri = uri or default_tracking_uri(runs)
    status = 0
    db = sqlite_path(uri)
    if db is not None:
        try:
            check_sqlite_store(db, runs / "cache")
            print(f"MLflow store {db}: " + ("ok" if db.exists() else "absent (a new store will be created)"))
        except StoreError as exc:
            print(str(exc))
            status = 2
    else:
        print(f"MLflow store {uri}: not a local SQLite file; not checked")
    store = ResultStore(runs / "cache" / "tests")
    keys = store.keys()
    bad = [(k, why) for k in keys if (why := store.verify(k)) is not None]
    print(f"result cache {store.root}: {len(keys)} tests, {len(bad)} damaged"
          + (" (they are recomputed by the next run)" if bad else ""))
    for k, why in bad[:10]:
        print(f"  damaged {store.root / k[:2] / k}: {why}")
    jobs = store.jobs()
    print(f"jobs recorded for `tbexp store rebuild`: {len(jobs)} ({store.jobs_dir})")
    if status == 0 and (db is None or db.exists()):
        try:
            found = mismatches(uri, store, jobs)
        except Exception as exc:  # noqa: BLE001 - a store that cannot be read is a finding, not a crash
            print(f"MLflow store {uri}: cannot be read ({type(exc).__name__}: {str(exc).splitlines()[0][:300]})")
            return 2
        for line in found:
            print(f"  mismatch: {line}")
        print(f"MLflow against the result cache: {len(found)} mismatch(es)"
              + ("; `tbexp store rebuild` relogs every job from the cache" if found else ""))
        if found:
            status = 3
    return status


def mismatches(uri: str, store, jobs: dict[str, dict]) -> list[str]:
    """Every way MLflow disagrees with the result cache, one line each.

    For each job recorded in the cache: no complete case run, more than one under one parent,
    or a case run whose outcome (tag ``tbexp.outcome_key``, metric ``tests_failed``) is not what
    the cached tests say; and any run, deleted or not, left ``RUNNING``.

    Parameters
    ----------
    uri : str
        The tracking URI.
    store : ResultStore
        The result cache.
    jobs : dict of str to dict
        The job manifests (:meth:`ResultStore.jobs`).
    """
    from mlflow.entities import ViewType
    from mlflow.tracking import MlflowClient

    from ...experiment.run.runner import outcome_key
    from ...experiment.run.study import DEFAULT_TIMEOUT
    from ...tracking._mlflow import TAG_COMPLETE, TAG_JOB_KEY, TAG_KIND, TAG_OUTCOME

    client = MlflowClient(uri)
    eids = [e.experiment_id for e in client.search_experiments(view_type=ViewType.ALL)]
    every: list[Any] = []  # mlflow Runs
    for eid in eids:
        token = None
        while True:
            page = client.search_runs([eid], run_view_type=ViewType.ALL, max_results=5000, page_token=token)
            every.extend(page)
            token = page.token
            if not token:
                break
    out = [f"run {r.info.run_id} ({r.data.tags.get(TAG_KIND, '?')}, {r.info.lifecycle_stage}) is left RUNNING"
           for r in every if r.info.status == "RUNNING"]
    cases: dict[str, list] = {}
    for r in every:
        if (r.info.lifecycle_stage == "active" and r.data.tags.get(TAG_KIND) == "case"
                and r.data.tags.get(TAG_COMPLETE) == "true"):
            cases.setdefault(r.data.tags.get(TAG_JOB_KEY, ""), []).append(r)
    for job_key, man in sorted(jobs.items()):
        name = f"job {man.get('cfg', {}).get('case', {}).get('name', '?')} ({job_key[:12]})"
        runs = cases.get(job_key, [])
        if not runs:
            out.append(f"{name}: in the cache, no complete case run in MLflow")
            continue
        parents: dict = {}
        for r in runs:
            parents.setdefault(r.data.tags.get("mlflow.parentRunId"), []).append(r.info.run_id)
        for par, ids in parents.items():
            if len(ids) > 1:
                out.append(f"{name}: logged {len(ids)} times under {par or 'the top level'}: {', '.join(ids)}")
        results = [store.get(k) for k in man.get("tests", [])]
        curve = [store.get(k) for k in man.get("curve", [])]
        curve_measured = [store.get(k) for k in man.get("curve_measured", [])]
        if any(r is None for r in results + curve):
            out.append(f"{name}: some of its tests are no longer in the cache")
            continue
        want = outcome_key(job_key, man.get("cfg", {}).get("timeout", DEFAULT_TIMEOUT), results, curve,
                           [r for r in curve_measured if r is not None])
        failed = sum(not r.ok for r in results)
        for r in runs:
            have = r.data.tags.get(TAG_OUTCOME)
            logged_failed = r.data.metrics.get("tests_failed")
            if have != want or logged_failed != failed:
                out.append(f"{name}: case run {r.info.run_id} says tests_failed={logged_failed:g}, the cache "
                           f"{failed} of {len(results)}" if logged_failed is not None and logged_failed != failed
                           else f"{name}: case run {r.info.run_id} has another outcome than the cache "
                                f"(a retry or rerun it does not show)")
    return out


def _rebuild(runs: Path, uri: str | None, experiment: str | None) -> int:
    from ...experiment.cache.results import ResultStore, aggregate
    from ...experiment.jobs.job import case_figures, study_description
    from ...experiment.jobs.joblog import job_log
    from ...experiment.run.runner import StudyOutcome
    from ...experiment.run.study import prepare
    from ...tracking.mlflow_tracker import MlflowTracker, default_tracking_uri

    uri = uri or default_tracking_uri(runs)
    db = sqlite_path(uri)
    if db is not None and db.exists():
        aside = db.with_name(f"{db.name}.{time.strftime('%Y%m%dT%H%M%S')}.bak")
        os.replace(db, aside)
        print(f"moved the old store aside: {aside}")
    store = ResultStore(runs / "cache" / "tests")
    jobs = store.jobs()
    if not jobs:
        print(f"no jobs recorded in {store.jobs_dir}: nothing to relog")
        return 2
    done = skipped = 0
    trackers: dict[str, MlflowTracker] = {}
    for job_key, man in sorted(jobs.items(), key=lambda kv: kv[1].get("written", 0)):
        cfg = dict(man["cfg"])
        cfg["runs_dir"] = str(runs)
        study = prepare(cfg, preflight=False)
        got = [store.get(k) for k in man["tests"]]
        got_curve = [store.get(k) for k in man.get("curve", [])]
        missing = sum(r is None for r in got + got_curve)
        results = [r for r in got if r is not None]
        curve = [r for r in got_curve if r is not None]
        if missing:
            print(f"job {study.case} ({job_key[:12]}): {missing} of its tests are not (or no longer) in the cache: "
                  "skipped; rerun its command to recompute them")
            skipped += 1
            continue
        exp = experiment or cfg.get("tracking", {}).get("experiment", "tbexp")
        tracker = trackers.get(exp) or trackers.setdefault(
            exp, MlflowTracker(uri, exp, runs, description=study_description(cfg)))
        curve_measured = [r for r in (store.get(k) for k in man.get("curve_measured", [])) if r is not None]
        outcome = StudyOutcome(study=study, results=results, rows=aggregate(results), curve=curve,
                               curve_measured=curve_measured, cached=len(results))
        figs = case_figures(outcome) if cfg.get("figures", {}).get("enabled", True) else {}
        now = time.time()
        jl = job_log(outcome, overrides=man.get("overrides", []),
                     config_yaml=man.get("config_yaml", json.dumps(cfg, indent=1)), started=man.get("written", now),
                     ended=man.get("written", now), figures=figs,
                     log_tests=bool(cfg.get("tracking", {}).get("log_tests", True)),
                     extra_tags={"tbexp.rebuilt": "true"})
        run_id = tracker.log_job(jl, force=True)
        print(f"job {study.case} ({job_key[:12]}): {len(results)} tests relogged as run {run_id} in {uri}")
        done += 1
    print(f"{done} job(s) relogged, {skipped} skipped")
    return 0 if not skipped else 3


def main(argv: list[str] | None = None) -> int:
    """``tbexp store check|rebuild [--runs-dir DIR] [--uri URI]``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``store`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code (0 ok, 2 a store could not be used, 3 ``check`` found MLflow and the cache disagree).
    """
    p = argparse.ArgumentParser(prog="tbexp store", description="check the stores of a study, or rebuild its "
                                "MLflow store from the result cache")
    sub = p.add_subparsers(dest="cmd", required=True)
    for name, text in (("check", "check the MLflow store and every cached result"),
                       ("rebuild", "move the MLflow store aside and relog every cached job into a fresh one")):
        sp = sub.add_parser(name, help=text, description=text)
        sp.add_argument("--runs-dir", default="runs", help="the study's runs folder (default: ./runs)")
        sp.add_argument("--uri", default=None, help="tracking URI (default: sqlite:///<runs-dir>/mlflow.db)")
        if name == "rebuild":
            sp.add_argument("--experiment", default=None, help="log every job to this experiment "
                            "(default: each job's tracking.experiment)")
    a = p.parse_args(argv)
    runs = Path(a.runs_dir).expanduser().resolve()
    if a.cmd == "check":
        return _check(runs, a.uri)
    return _rebuild(runs, a.uri, a.experiment)
