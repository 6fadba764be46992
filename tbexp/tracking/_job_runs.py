"""A job's runs as the store writes them: new run ids, MLflow's source tags, the parent links,
params and tags cut to MLflow's limits, and the metric rows (:class:`~.bulk.PreparedRun`)."""

from __future__ import annotations

import getpass
import os
import sys
import time

from ._mlflow import git_commit
from .base import JobLog
from .bulk import PreparedRun, new_run_id

__all__ = ["PARAM_MAX", "TAG_MAX", "ms", "source_tags", "prepare_runs"]

#: the longest param and tag values MLflow stores (longer ones are cut)
PARAM_MAX, TAG_MAX = 6000, 8000


def ms(t: float | None) -> int:
    """A time (s since the epoch; now when None) in ms, as MLflow stores it."""
    return int(1000 * (time.time() if t is None else t))


def source_tags() -> dict[str, str]:
    """MLflow's standard source tags: what ran, from which commit, by whom."""
    commit = git_commit()
    tags = {
        "mlflow.source.name": "tbexp",
        "tbexp.command": " ".join(["tbexp", *sys.argv[1:]])[:4000],
        "mlflow.source.type": "LOCAL",
        "mlflow.user": _user(),
    }
    if commit != "unknown":
        tags["mlflow.source.git.commit"] = commit.removesuffix("-dirty")
        tags["tbexp.git_dirty"] = str(commit.endswith("-dirty")).lower()
    return tags


def _user() -> str:
    try:
        return getpass.getuser()
    except Exception:  # pragma: no cover - no passwd entry in a container
        return os.environ.get("USER", "unknown")


def prepare_runs(job: JobLog, parent: str | None, root_run_id: str | None) -> tuple[dict[str, str], list[PreparedRun]]:
    """``(run key -> run id, the prepared runs)`` of every run of ``job``, its root first.

    Parameters
    ----------
    job : JobLog
        The job's runs.
    parent : str or None
        The run the job's root goes under (the sweep run); other runs without a parent are
        top level.
    root_run_id : str or None
        The root's id when it already exists (opened when the work started); else new.
    """
    now = time.time()
    ids = {r.key: new_run_id() for r in job.runs}
    if root_run_id is not None:
        ids[job.root.key] = root_run_id
    src = source_tags()
    prepared = []
    for r in job.runs:
        # the root goes under the job's parent; other runs without a parent are top level (flat)
        parent_id = ids[r.parent] if r.parent is not None else (parent if r is job.root else None)
        tags = {**src, **{k: str(v)[:TAG_MAX] for k, v in r.tags.items()}}
        tags = {k: v.replace("{case_run}", ids[job.root.key]) for k, v in tags.items()}
        if parent_id:
            tags["mlflow.parentRunId"] = parent_id
        end = ms(r.end_time if r.end_time is not None else now)
        metrics = [(k, float(v), end, 0) for k, v in r.metrics.items()]
        metrics += [(k, float(v), end, int(s)) for k, pts in r.series.items() for s, v in pts]
        pr = PreparedRun(ids[r.key], r.name, tags, {k: str(v)[:PARAM_MAX] for k, v in r.params.items()},
                         metrics, r.status, ms(r.start_time if r.start_time is not None else now), end,
                         user=src["mlflow.user"])
        prepared.append(pr)
    return ids, prepared
