"""The MLflow tracker: the only code that talks to MLflow.

Layout of a study (one experiment per study, ``mlflow.experimentKind`` =
``custom_model_development`` so MLflow 3 opens it as a machine-learning experiment, with a
description in ``mlflow.note.content``); see ``docs/mlflow.md``:

- *sweep* run (multirun only): the comparison across the jobs (``comparison.csv``,
  ``fig4_comparison.png``, landscapes);
- *case* run (one per Hydra job, child of the sweep run): the resolved config as params,
  step-indexed ``fig4/*`` metrics (one step per grid angle, step = input energy in µJ kg⁻¹ m⁻²), the
  dataset (``mlflow.log_input``), ``config.yaml``, ``.hydra/``, tables and ``fig4_<case>.png``;
- *angle* runs (top level, tags ``case``, ``tbexp.case_run``): per-angle mean/std/n;
- *series* runs (top level, one per repeat): the ``fig4/*`` metrics of that repeat over
  the grid, grouped by case in the UI for mean and min–max bands;
- *test* runs (children of their angle run): one per test.

A job's runs are written at its end in one transaction on SQLite (:mod:`.bulk`); its case
run is opened when the work starts (true duration) and closed FINISHED / FAILED / KILLED.
Logging is idempotent per job (the case run carries the job's key); the runs are prepared
for the store by :mod:`._job_runs`.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ._job_runs import PARAM_MAX, TAG_MAX, ms, prepare_runs, source_tags
from ._mlflow import (
    EXPERIMENT_KIND,
    TAG_COMPLETE,
    TAG_JOB_KEY,
    TAG_KIND,
    TAG_OUTCOME,
    TAG_SUMMARY,
    TAG_SUPERSEDED,
    TAG_SWEEP_KEY,
    TrackingUnavailable,
    cached_client,
    check_reachable,
    default_tracking_uri,
    flatten,
    git_commit,
    prepare_store,
    resolve_tracking_uri,
    retry,
)
from .artifacts import FIGURE_DPI, read_csv_text, to_png, write_artifacts
from .base import Artifact, DatasetLog, JobLog, NullTracker, run_status
from .bulk import (
    PreparedRun,
    batches,
    insert_runs_api,
    insert_runs_sqlalchemy,
    supports_bulk,
    tracking_store,
)
from .probe import SqliteProbe

__all__ = [
    "MlflowTracker",
    "Tracker",
    "tracker_from_config",
    "to_png",
    "write_artifacts",
    "read_csv_text",
    "resolve_tracking_uri",
    "default_tracking_uri",
    "prepare_store",
    "check_reachable",
    "flatten",
    "git_commit",
    "TrackingUnavailable",
    "TAG_KIND", "TAG_JOB_KEY", "TAG_COMPLETE", "TAG_SWEEP_KEY", "TAG_SUMMARY", "TAG_OUTCOME", "TAG_SUPERSEDED",
]


class _Handle:
    def __init__(self, tracker: MlflowTracker, run_id: str):
        self.tracker, self.run_id = tracker, run_id

    def log(self, metrics=None, params=None, tags=None) -> None:
        self.tracker.log(self.run_id, metrics=metrics, params=params, tags=tags)

    def log_artifacts(self, artifacts: Mapping[str, Artifact]) -> None:
        self.tracker.log_artifacts(self.run_id, artifacts)


class MlflowTracker:
    """Logs runs to one MLflow experiment (a SQLite store or a tracking server)."""

    enabled = True

    def __init__(self, uri: str, experiment: str, runs_dir: str | Path | None = None, *, batch_size: int = 900,
                 description: str | None = None, system_metrics: bool = False, dpi: int = FIGURE_DPI):
        os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
        if uri.startswith(("http://", "https://")):
            # fail in seconds, not minutes, when a server goes away mid-sweep (results stay cached)
            os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
            os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "30")
        self.uri = uri
        self._name, self._runs_dir, self._description = experiment, runs_dir, description
        self._client = None
        self._experiment_id: str | None = None
        self.batch_size = max(1, min(1000, int(batch_size)))
        self.system_metrics = bool(system_metrics)
        self.dpi = dpi
        check_reachable(uri)
        self.probe = SqliteProbe(uri) if uri.startswith("sqlite:///") else None
        found = self.probe.experiment(experiment) if self.probe else None
        if found and found[1].get("mlflow.experimentKind") == EXPERIMENT_KIND and (
                not description or found[1].get("mlflow.note.content")):
            self._experiment_id = found[0]  # ready: MLflow is imported only when something is written
        else:
            self._connect()
        self.store_calls = 0  # writes issued by log_job (reported by benchmarks)

    def _connect(self):
        if self._client is None:
            self._client = cached_client(self.uri)
            self._experiment_id = prepare_store(self.uri, self._name, self._runs_dir, self._client,
                                                description=self._description)
        return self._client

    @property
    def client(self):
        """The MlflowClient (created, and MLflow imported, on first use)."""
        return self._connect()

    @property
    def experiment_id(self) -> str:
        if self._experiment_id is None:
            self._connect()
        assert self._experiment_id is not None  # _connect sets it (or raises)
        return self._experiment_id

    # --- runs opened and closed around work ----------------------------------------------------
    @contextmanager
    def run(self, name: str, tags: Mapping[str, Any] | None = None, *, parent: str | None = None,
            start_time: float | None = None, run_id: str | None = None) -> Iterator[_Handle]:
        """Open (or reopen ``run_id``) a run; close it FINISHED / FAILED / KILLED on exit."""
        if run_id is None:
            run_id = self.start_run(name, tags or {}, parent, start_time=start_time)
        else:
            retry(self.client.update_run, run_id, status="RUNNING")
        monitor = self._monitor(run_id)
        exc: BaseException | None = None
        try:
            yield _Handle(self, run_id)
        except BaseException as e:
            exc = e
            raise
        finally:
            if monitor is not None:
                with contextlib.suppress(Exception):  # pragma: no cover - the monitor never hides the run's end
                    monitor.finish()
            self._close(run_id, exc)

    def _close(self, run_id: str, exc: BaseException | None) -> None:
        status = run_status(exc)
        try:
            if exc is not None:
                retry(self.client.set_tag, run_id, "tbexp.error", f"{type(exc).__name__}: {exc}"[:TAG_MAX])
            retry(self.client.set_terminated, run_id, status)
        except Exception as e:  # the store is gone: never hide the original error
            if exc is None:
                raise
            print(f"tbexp: could not mark MLflow run {run_id} {status}: {type(e).__name__}: {e}", file=sys.stderr)

    def _monitor(self, run_id: str):
        if not self.system_metrics:
            return None
        try:
            from mlflow.system_metrics.system_metrics_monitor import SystemMetricsMonitor

            m = SystemMetricsMonitor(run_id, sampling_interval=2, samples_before_logging=1, tracking_uri=self.uri)
            m.start()
            return m
        except Exception as exc:  # psutil missing: say so once, go on
            print(f"tbexp: system metrics unavailable ({type(exc).__name__}: {exc}); pip install psutil",
                  file=sys.stderr)
            return None

    # --- primitives ----------------------------------------------------------------------------
    def start_run(self, name: str, tags: Mapping[str, Any], parent: str | None = None, *,
                  start_time: float | None = None) -> str:
        t = {**source_tags(), **{k: str(v)[:TAG_MAX] for k, v in tags.items()}}
        if parent:
            t["mlflow.parentRunId"] = parent
        run = retry(self.client.create_run, self.experiment_id, start_time=ms(start_time), tags=t, run_name=name)
        return run.info.run_id

    def log(self, run_id: str, metrics: Mapping[str, float] | None = None, params: Mapping[str, Any] | None = None,
            tags: Mapping[str, Any] | None = None) -> None:
        pr = PreparedRun(run_id, "", {k: str(v)[:TAG_MAX] for k, v in (tags or {}).items()},
                         {k: str(v)[:PARAM_MAX] for k, v in (params or {}).items()},
                         [(k, float(v), ms(None), 0) for k, v in (metrics or {}).items()], "", 0, 0)
        for bm, bp, bt in batches(pr):
            retry(self.client.log_batch, run_id, metrics=bm, params=bp, tags=bt)

    def log_text(self, run_id: str, text: str, name: str) -> None:
        retry(self.client.log_text, run_id, text, name)

    def log_png(self, run_id: str, png: bytes, name: str, artifact_path: str | None = None) -> None:
        self.log_artifacts(run_id, {f"{artifact_path}/{name}" if artifact_path else name: png})

    def log_figure(self, run_id: str, fig, name: str, dpi: int | None = None, artifact_path: str | None = None) -> None:
        self.log_png(run_id, to_png(fig, dpi or self.dpi), name, artifact_path)

    def log_artifacts(self, run_id: str, artifacts: Mapping[str, Artifact], *, artifact_uri: str | None = None
                      ) -> None:
        """Every artifact of a run in one upload (a temporary folder).

        With ``artifact_uri`` (the run's, known to the caller) the run is not read back from
        the store to find where its artifacts go.
        """
        if not artifacts:
            return
        with tempfile.TemporaryDirectory() as tmp:
            write_artifacts(Path(tmp), artifacts, self.dpi)
            if artifact_uri is None:
                retry(self.client.log_artifacts, run_id, tmp)
            else:
                from mlflow.store.artifact.artifact_repository_registry import get_artifact_repository

                retry(get_artifact_repository(artifact_uri, tracking_uri=self.uri).log_artifacts, tmp)

    def finish(self, run_id: str, status: str = "FINISHED") -> None:
        retry(self.client.set_terminated, run_id, status)

    set_run_status = finish

    def get_tag(self, run_id: str, key: str) -> str | None:
        got = self.probe.run(run_id) if self.probe else None
        if got is not None:
            return got[1].get(key)
        return self.client.get_run(run_id).data.tags.get(key)

    def get_status(self, run_id: str) -> str:
        got = self.probe.run(run_id) if self.probe else None
        return got[0] if got is not None else self.client.get_run(run_id).info.status

    # --- jobs ----------------------------------------------------------------------------------
    def _search(self, flt: str, max_results: int = 1000, order_by=None) -> list:
        return self.client.search_runs([self.experiment_id], filter_string=flt, max_results=max_results,
                                       order_by=order_by)

    def find_job(self, job_key: str, parent: str | None, *, force: bool = False) -> str | None:
        """A complete job with this key under ``parent`` (reused); incomplete remains are deleted."""
        if self.probe and not force:
            rid = self.probe.complete_job(self.experiment_id, job_key, parent)
            if rid:
                return rid
        for old in self._search(f"tags.`{TAG_JOB_KEY}` = '{job_key}'", 100):
            complete = old.data.tags.get(TAG_COMPLETE) == "true"
            same_parent = old.data.tags.get("mlflow.parentRunId") == parent
            if complete and not force and same_parent:
                return old.info.run_id
            if not complete or same_parent:  # a killed job's remains, or the run being replaced
                self.delete_job(old)
        return None

    def delete_job(self, root) -> None:
        """Delete a job's runs: its root and every run tagged with it (or below it)."""
        rid = root.info.run_id
        for r in self._search(f"tags.`tbexp.case_run` = '{rid}'", 50000):
            self.delete_tree(r.info.run_id, r)
        self.delete_tree(rid, root)

    def supersede(self, old_run_id: str, new_run_id: str) -> None:
        """Replace a job's case run: the old one is tagged with its successor, then it and its runs are
        deleted (MLflow's soft delete: kept as history, restorable with ``mlflow runs restore``)."""
        retry(self.client.set_tag, old_run_id, TAG_SUPERSEDED, new_run_id)
        retry(self.client.set_tag, new_run_id, "tbexp.replaces", old_run_id)
        self.delete_job(self.client.get_run(old_run_id))

    def find_sweep(self, sweep_key: str) -> str | None:
        if self.probe:
            rid = self.probe.sweep(self.experiment_id, sweep_key)
            if rid:
                return rid
        runs = [r for r in self._search(f"tags.`{TAG_SWEEP_KEY}` = '{sweep_key}'", 10,
                                        ["attributes.start_time DESC"]) if r.info.lifecycle_stage == "active"]
        return runs[0].info.run_id if runs else None

    def reopen(self, run_id: str) -> None:
        retry(self.client.update_run, run_id, status="RUNNING")

    def delete_tree(self, run_id: str, run=None) -> None:
        """Delete a run and all its descendants; one still RUNNING (a killed job's) is closed KILLED first.

        Parameters
        ----------
        run_id : str
            The run.
        run : mlflow.entities.Run, optional
            The run as already read (its status); read from the store when not given.
        """
        for k in self._search(f"tags.`mlflow.parentRunId` = '{run_id}'", 50000):
            self.delete_tree(k.info.run_id, k)
        status = run.info.status if run is not None else self.get_status(run_id)
        if status == "RUNNING":  # never a deleted run that still says RUNNING
            retry(self.client.set_terminated, run_id, "KILLED")
        retry(self.client.delete_run, run_id)

    def children(self, run_id: str, kind: str | None = None) -> list:
        flt = f"tags.`mlflow.parentRunId` = '{run_id}'"
        if kind:
            flt += f" and tags.`{TAG_KIND}` = '{kind}'"
        return self._search(flt, 50000)

    def log_job(self, job: JobLog, *, parent: str | None = None, force: bool = False,
                root_run_id: str | None = None,
                late_artifacts: Callable[[], Mapping[str, Artifact]] | None = None) -> str:
        """Write every run of ``job`` (few store calls); the root's run id.

        With ``root_run_id`` the root already exists (opened with :meth:`run` when the work
        started): its params, metrics and tags are added and its children written; the
        caller's context closes it. Without, a complete job with the same key under the same
        parent is reused and nothing is written. ``late_artifacts`` is called after every run
        and artifact is written, just before the job is marked complete: what it returns is
        logged as more artifacts of the root (figures drawn meanwhile elsewhere).
        """
        if root_run_id is None:
            found = self.find_job(job.job_key, parent, force=force)
            if found:
                return found
        ids, prepared = prepare_runs(job, parent, root_run_id)
        root = prepared[0]
        root.tags[TAG_JOB_KEY] = job.job_key
        if root_run_id is not None:
            root.tags.pop("mlflow.parentRunId", None)
            root.tags.pop("mlflow.runName", None)
            for bm, bp, bt in batches(root):
                retry(self.client.log_batch, root_run_id, metrics=bm, params=bp, tags=bt)
                self.store_calls += 1
            prepared = prepared[1:]
        store = tracking_store(self.client)
        uris: dict[str, str] = {}  # run id -> artifact URI, where the store is written here
        if prepared and supports_bulk(store):
            loc = self.client.get_experiment(self.experiment_id).artifact_location
            retry(insert_runs_sqlalchemy, store, self.experiment_id, loc, prepared)
            # the URIs the inserted rows name (the root, made by create_run, is read back)
            uris = {pr.run_id: f"{loc.rstrip('/')}/{pr.run_id}/artifacts" for pr in prepared}
            self.store_calls += 1
        elif prepared:
            real = insert_runs_api(self.client, self.experiment_id, prepared, retry=retry)
            ids = {k: real.get(v, v) for k, v in ids.items()}
            self.store_calls += 3 * len(prepared)
        for r in job.runs:
            if r.artifacts:
                self.log_artifacts(ids[r.key], r.artifacts, artifact_uri=uris.get(ids[r.key]))
                self.store_calls += 1
            if r.datasets:
                self.log_datasets(ids[r.key], r.datasets)
                self.store_calls += 1
        rid = ids[job.root.key]
        late = late_artifacts() if late_artifacts is not None else {}
        if late:
            self.log_artifacts(rid, late, artifact_uri=uris.get(rid))
            self.store_calls += 1
        retry(self.client.set_tag, rid, TAG_COMPLETE, "true")
        self.store_calls += 1
        return rid

    def log_datasets(self, run_id: str, datasets: list[DatasetLog]) -> None:
        import json

        from mlflow.entities import Dataset, DatasetInput, InputTag

        ins = [DatasetInput(Dataset(name=d.name, digest=d.digest[:36], source_type=d.source_type,
                                    source=json.dumps({"uri": d.source}), schema=json.dumps(dict(d.schema)),
                                    profile=json.dumps(dict(d.profile))),
                            tags=[InputTag("mlflow.data.context", d.context)]) for d in datasets]
        retry(self.client.log_inputs, run_id, datasets=ins)

    # --- saved views of the UI ------------------------------------------------------------------
    def save_views(self, label: str, run_id: str, search: str) -> dict[str, str]:
        """Write the saved views (Fig. 4, angles) of the jobs ``search`` selects; ``{view name: link}``.

        The links open MLflow 3.18's UI in its Model-training mode, on the view (see
        :mod:`tbexp.tracking.views`); the views are also in the experiment page's saved views.
        """
        from .views import save_views, sweep_views, ui_base_url, view_link

        views = sweep_views(label, f"tbexp-{run_id}", search)
        save_views(self.client, self.experiment_id, views)
        base = ui_base_url(self.uri)
        return {name: view_link(base, self.experiment_id, key, charts=key.endswith("-fig4"))
                for key, (name, _) in views.items()}

    # --- reading back ----------------------------------------------------------------------------
    def read_text(self, run_id: str, name: str) -> str:
        with tempfile.TemporaryDirectory() as tmp:
            return Path(self.client.download_artifacts(run_id, name, tmp)).read_text()


#: The historical name: ``Tracker(uri, experiment, runs_dir)`` is the MLflow tracker.
Tracker = MlflowTracker


def tracker_from_config(tracking_cfg: Mapping[str, Any], runs_dir: str | Path, *, description: str | None = None
                        ) -> MlflowTracker | NullTracker:
    """The tracker a ``tracking`` config asks for (a :class:`NullTracker` when disabled).

    Parameters
    ----------
    tracking_cfg : mapping of str to Any
        The ``tracking`` config section (``enabled``, ``uri``, ``experiment``, ``batch_size``,
        ``system_metrics``).
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder (the default SQLite store).
    description : str, optional
        The experiment's description.
    """
    if not tracking_cfg.get("enabled", True):
        return NullTracker()
    from ..errors import TbexpError

    uri = resolve_tracking_uri(tracking_cfg, runs_dir)
    try:
        return MlflowTracker(uri, tracking_cfg.get("experiment", "tbexp"), runs_dir,
                             batch_size=tracking_cfg.get("batch_size", 900), description=description,
                             system_metrics=bool(tracking_cfg.get("system_metrics", False)))
    except TbexpError:
        raise
    except Exception as exc:  # noqa: BLE001 - MLflow's own errors (a full disk, a broken URI): one line, exit 2
        reason = (str(exc).splitlines() or [type(exc).__name__])[0][:400]
        raise TrackingUnavailable(f"MLflow store {uri} cannot be opened ({type(exc).__name__}: {reason}); "
                                  "nothing was run") from None
