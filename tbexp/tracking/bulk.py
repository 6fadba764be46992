"""Writing many MLflow runs at the cost of a few store calls.

A job has one case run, one run per angle, one per test and one per repeat series
(≈ 100 runs for a Case 3 job). Through the public API each run costs ``create_run`` +
``log_batch`` + ``set_terminated`` (three transactions, three fsyncs on SQLite, three
HTTP round trips on a server).

- :func:`insert_runs_sqlalchemy` writes every run of a job, its tags, params and metrics
  (history and latest values) in **one transaction** of MLflow's own SQLAlchemy store,
  using the store's ORM models — what ``create_run``/``log_batch``/``update_run_info``
  write, without a commit per call. Either the whole job is written or nothing.
- :func:`insert_runs_api` is the general path (a tracking server, another store): the
  same runs through the public client, ``log_batch`` chunks per run, in a few threads.

Both take :class:`PreparedRun` objects whose ids were assigned up front, so children can
name their parent before it exists in the store.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

__all__ = ["PreparedRun", "batches", "new_run_id", "tracking_store", "supports_bulk", "insert_runs_sqlalchemy",
           "insert_runs_api"]

MAX_PARAMS, MAX_TAGS, MAX_ENTRIES = 100, 100, 1000  # MLflow's log_batch limits


def new_run_id() -> str:
    return uuid.uuid4().hex


@dataclass
class PreparedRun:
    """A run ready to write: every value a string (tags/params) or float (metrics)."""

    run_id: str
    name: str
    tags: dict[str, str]
    params: dict[str, str]
    metrics: list[tuple[str, float, int, int]]  # key, value, timestamp (ms), step
    status: str
    start_time: int  # ms
    end_time: int  # ms
    user: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def tracking_store(client: Any) -> Any | None:
    """The tracking store behind an ``MlflowClient`` (a private attribute), or ``None``.

    This module is tbexp's one adapter to MLflow's private API (the store, its ORM models,
    its validators): where an MLflow release moves or renames any of them, :func:`supports_bulk`
    says no and the runs go through the public client (:func:`insert_runs_api`) instead.
    """
    try:
        return client._tracking_client.store
    except AttributeError:
        return None


def _private_api() -> type | None:
    """MLflow's SQLAlchemy store class if every private piece the one-transaction path uses exists."""
    try:
        from mlflow.store.tracking.dbmodels.models import (  # noqa: F401 - presence checked
            SqlLatestMetric,
            SqlMetric,
            SqlParam,
            SqlRun,
            SqlTag,
        )
        from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore
        from mlflow.utils.validation import _validate_metric, _validate_param, _validate_tag  # noqa: F401
    except ImportError:
        return None
    return SqlAlchemyStore


def supports_bulk(store: Any) -> bool:
    """Whether ``store`` is MLflow's SQLAlchemy store and this MLflow has what the one-transaction path uses.

    Parameters
    ----------
    store : Any
        The client's tracking store (:func:`tracking_store`), or ``None``.
    """
    cls = _private_api()
    # the session maker is set on the instance (SqlAlchemyStore.__init__)
    return cls is not None and isinstance(store, cls) and callable(getattr(store, "ManagedSessionMaker", None))


def insert_runs_sqlalchemy(store: Any, experiment_id: str, artifact_root: str, runs: Sequence[PreparedRun]) -> None:
    """Insert ``runs`` (new ids) into an MLflow SQLAlchemy store in one transaction.

    The rows are those MLflow's ``create_run``, ``log_batch`` and ``update_run_info`` write
    (the ``runs``, ``tags``, ``params``, ``metrics`` and ``latest_metrics`` tables, MLflow's own
    table definitions), inserted with one multi-row ``INSERT`` per table: MLflow's ORM unit of
    work flushed each run and queried its latest metrics one by one, 75 % of a job's logging.
    A run's latest value of a metric is the one with the largest ``(step, timestamp, value)``,
    the first of equals, as MLflow keeps it.

    Parameters
    ----------
    store : mlflow.store.tracking.sqlalchemy_store.SqlAlchemyStore
        The store.
    experiment_id : str
        The experiment of every run.
    artifact_root : str
        The experiment's artifact location (each run's is ``<root>/<run id>/artifacts``).
    runs : sequence of PreparedRun
        The runs, parents before children.
    """
    from mlflow.entities import LifecycleStage, SourceType
    from mlflow.store.tracking.dbmodels.models import SqlLatestMetric, SqlMetric, SqlParam, SqlRun, SqlTag
    from mlflow.utils.mlflow_tags import MLFLOW_RUN_NAME
    from mlflow.utils.validation import _validate_metric, _validate_param, _validate_tag

    local = SourceType.to_string(SourceType.LOCAL)
    rows: dict[Any, list[dict]] = {t: [] for t in (SqlRun, SqlTag, SqlParam, SqlMetric, SqlLatestMetric)}
    for r in runs:
        tags = dict(r.tags)
        tags[MLFLOW_RUN_NAME] = r.name
        for k, v in tags.items():
            _validate_tag(k, v)
        for k, v in r.params.items():
            _validate_param(k, v)
        rows[SqlRun].append({
            "name": r.name, "artifact_uri": f"{artifact_root.rstrip('/')}/{r.run_id}/artifacts", "run_uuid": r.run_id,
            "experiment_id": int(experiment_id), "source_type": local, "source_name": tags.get("mlflow.source.name", ""),
            "entry_point_name": "", "user_id": r.user, "status": r.status, "start_time": r.start_time, "end_time": r.end_time,
            "deleted_time": None, "source_version": tags.get("mlflow.source.git.commit", "")[:50],
            "lifecycle_stage": LifecycleStage.ACTIVE})
        rows[SqlTag] += [{"key": k, "value": v, "run_uuid": r.run_id} for k, v in tags.items()]
        rows[SqlParam] += [{"key": k, "value": v, "run_uuid": r.run_id} for k, v in r.params.items()]
        seen = set()
        latest: dict[str, dict] = {}
        for key, value, ts, step in r.metrics:
            _validate_metric(key, value, ts, step)
            if (key, ts, step, value) in seen:
                continue
            seen.add((key, ts, step, value))
            is_nan, val = store.sanitize_metric_value(float(value))
            m = {"key": key, "value": val, "timestamp": ts, "step": step, "is_nan": is_nan, "run_uuid": r.run_id}
            rows[SqlMetric].append(m)
            old = latest.get(key)
            if old is None or (step, ts, val) > (old["step"], old["timestamp"], old["value"]):
                latest[key] = m
        rows[SqlLatestMetric] += latest.values()
    try:
        session_maker = store.ManagedSessionMaker(read_only=False)
    except TypeError:  # an older MLflow (3.9 has no read_only): every session writes
        session_maker = store.ManagedSessionMaker()
    with session_maker as session:
        for model, values in rows.items():  # parents (runs) first: the others reference them
            if values:
                session.execute(model.__table__.insert(), values)


def batches(r: PreparedRun):
    """``log_batch`` chunks (metrics, params, tags) of a run within MLflow's limits.

    Parameters
    ----------
    r : PreparedRun
        The run.

    Yields
    ------
    tuple of list
        ``(metrics, params, tags)`` as MLflow entities, each chunk within ``log_batch``'s limits.
    """
    from mlflow.entities import Metric, Param, RunTag

    ms = [Metric(k, float(v), ts, st) for k, v, ts, st in r.metrics]
    ps = [Param(k, v) for k, v in r.params.items()]
    tg = [RunTag(k, v) for k, v in r.tags.items() if k != "mlflow.parentRunId"]
    while ms or ps or tg:
        bp, ps = ps[:MAX_PARAMS], ps[MAX_PARAMS:]
        bt, tg = tg[:MAX_TAGS], tg[MAX_TAGS:]
        room = MAX_ENTRIES - len(bp) - len(bt)
        bm, ms = ms[:room], ms[room:]
        yield bm, bp, bt


def insert_runs_api(client: Any, experiment_id: str, runs: Sequence[PreparedRun], *, threads: int = 4,
                    retry=lambda fn, *a, **k: fn(*a, **k)) -> dict[str, str]:
    """Create ``runs`` through the public client; returns ``{prepared id: real run id}``.

    Parents are created before their children (the order of ``runs``); runs of the same
    depth are written concurrently by ``threads`` threads.

    Parameters
    ----------
    client : mlflow.tracking.MlflowClient
        The client of the store.
    experiment_id : str
        The experiment of every run.
    runs : sequence of PreparedRun
        The runs, parents before children.
    threads : int
        Concurrent writers per depth.
    retry : callable
        Wraps every store call (:func:`tbexp.tracking._mlflow.retry`).
    """
    ids: dict[str, str] = {}

    def depth(r: PreparedRun, by_id: dict[str, PreparedRun]) -> int:
        d, p = 0, r.tags.get("mlflow.parentRunId")
        while p in by_id:
            d, p = d + 1, by_id[p].tags.get("mlflow.parentRunId")
        return d

    by_id = {r.run_id: r for r in runs}
    levels: dict[int, list[PreparedRun]] = {}
    for r in runs:
        levels.setdefault(depth(r, by_id), []).append(r)

    def one(r: PreparedRun) -> None:
        parent = r.tags.get("mlflow.parentRunId")
        tags = {"mlflow.parentRunId": ids.get(parent, parent)} if parent else {}
        run = retry(client.create_run, experiment_id, start_time=r.start_time, tags=tags, run_name=r.name)
        rid = run.info.run_id
        ids[r.run_id] = rid
        for bm, bp, bt in batches(r):
            retry(client.log_batch, rid, metrics=bm, params=bp, tags=bt)
        retry(client.set_terminated, rid, r.status, end_time=r.end_time)

    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        for d in sorted(levels):
            list(pool.map(one, levels[d]))
    return ids
