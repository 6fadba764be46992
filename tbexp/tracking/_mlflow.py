"""MLflow store helpers: the URI, one client per store, the experiment (kind and description)."""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import StoreError

__all__ = ["TrackingUnavailable", "default_tracking_uri", "resolve_tracking_uri", "cached_client",
           "check_reachable", "prepare_store", "is_database_uri", "masked", "flatten", "git_commit", "retry", "EXPERIMENT_KIND",
           "check_uri_scheme", "URI_SCHEMES", "TAG_JOB_KEY", "TAG_COMPLETE", "TAG_KIND", "TAG_SWEEP_KEY", "TAG_SUMMARY",
           "TAG_OUTCOME", "TAG_SUPERSEDED"]

TAG_JOB_KEY = "tbexp.job_key"
TAG_COMPLETE = "tbexp.complete"
TAG_OUTCOME = "tbexp.outcome_key"  # what the job's runs say (changes with any test's status)
TAG_SUPERSEDED = "tbexp.superseded_by"  # on a replaced case run: the run that replaced it
TAG_KIND = "tbexp.kind"
TAG_SWEEP_KEY = "tbexp.sweep_key"
TAG_SUMMARY = "tbexp.summary_key"

#: MLflow 3's experiment kind for model development (the UI's "Machine learning" mode); without
#: the tag an experiment opens in the GenAI view. From mlflow/server/js (ExperimentKind enum).
EXPERIMENT_KIND = "custom_model_development"


class TrackingUnavailable(StoreError, RuntimeError):
    """The tracking server or store cannot be reached or written (nothing ran: exit 2)."""


def default_tracking_uri(runs_dir: str | Path) -> str:
    """``sqlite:///<runs_dir>/mlflow.db`` with ``runs_dir`` made absolute.

    Parameters
    ----------
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder.
    """
    return f"sqlite:///{Path(runs_dir).resolve() / 'mlflow.db'}"


def resolve_tracking_uri(tracking_cfg: Mapping[str, Any] | None, runs_dir: str | Path) -> str:
    """``tracking.uri`` if set, else ``MLFLOW_TRACKING_URI``, else ``sqlite:///<runs_dir>/mlflow.db``.

    An explicit ``tracking.uri=`` (on the command line or in a config) wins over the
    environment: the environment is the default of a shell, the override is what was asked.

    Parameters
    ----------
    tracking_cfg : mapping of str to Any, optional
        The ``tracking`` config section.
    runs_dir : str or pathlib.Path
        The study's ``runs/`` folder.
    """
    uri = (tracking_cfg or {}).get("uri")
    if uri:
        return str(uri)
    return os.environ.get("MLFLOW_TRACKING_URI") or default_tracking_uri(runs_dir)


#: the tracking URI schemes MLflow's client can use (a database URI may name a driver: ``postgresql+psycopg2``)
URI_SCHEMES = ("file", "sqlite", "http", "https", "postgresql", "postgres", "mysql", "mssql", "databricks",
               "databricks-uc", "uc")


def check_uri_scheme(uri: str) -> None:
    """Raise :class:`TrackingUnavailable` naming the URI and where it came from, if MLflow cannot use its scheme.

    Parameters
    ----------
    uri : str
        The tracking URI.
    """
    scheme = uri.split("://", 1)[0].split("+", 1)[0].lower() if "://" in uri else (
        uri.split(":", 1)[0].lower() if ":" in uri and not Path(uri).is_absolute() else "")
    if scheme and scheme not in URI_SCHEMES:
        origin = ("MLFLOW_TRACKING_URI" if os.environ.get("MLFLOW_TRACKING_URI") == uri else "tracking.uri")
        raise TrackingUnavailable(f"{origin}={uri!r}: no MLflow store of scheme {scheme!r}; use sqlite:///<file>, "
                                  "http(s)://<host>:<port>, postgresql://… or file:<folder>")


_CLIENTS: dict[str, Any] = {}


def cached_client(uri: str):
    """One MlflowClient per store and process (a new SQLite store is seeded by :func:`~tbexp.tracking.template.seed_store`).

    Parameters
    ----------
    uri : str
        The tracking store.

    Returns
    -------
    mlflow.tracking.MlflowClient
        The client of ``uri`` (created, and MLflow imported, on the first call).
    """
    if uri not in _CLIENTS:
        from mlflow.tracking import MlflowClient

        if uri.startswith("sqlite:///"):  # a new store: a copy of an empty one (MLflow's migrations take seconds)
            from .template import create_store

            db = Path(uri[len("sqlite:///"):])
            if db.parent.is_dir():
                create_store(db)  # complete or not at all (a full disk leaves no half store)

        _CLIENTS[uri] = MlflowClient(tracking_uri=uri)
    return _CLIENTS[uri]


#: SQLAlchemy database URIs MLflow stores runs in directly (besides SQLite): a group's shared database
DATABASE_SCHEMES = ("postgresql", "mysql", "mssql")


def is_database_uri(uri: str) -> bool:
    """``postgresql://``, ``postgresql+psycopg2://``, ``mysql+pymysql://``…: a database server MLflow
    writes to directly (tbexp's one-transaction bulk path, like SQLite).

    Parameters
    ----------
    uri : str
        The tracking store.
    """
    scheme = uri.split("://", 1)[0] if "://" in uri else ""
    return scheme.split("+", 1)[0] in DATABASE_SCHEMES


def masked(uri: str) -> str:
    """``uri`` with the password (``user:secret@``) replaced by ``***``."""
    if "://" not in uri or "@" not in uri.split("://", 1)[1].split("/", 1)[0]:
        return uri
    scheme, rest = uri.split("://", 1)
    cred, host = rest.split("@", 1)
    return f"{scheme}://{cred.split(':', 1)[0]}{':***' if ':' in cred else ''}@{host}"


def check_reachable(uri: str, timeout: float = 10.0) -> None:
    """Raise :class:`TrackingUnavailable` (fast, with the URI) if the store cannot be used.

    Parameters
    ----------
    uri : str
        The tracking store (``sqlite:///…``: its folder must be writable; ``http(s)://…``: the
        server's ``/health`` must answer).
    timeout : float
        Seconds to wait for a server.
    """
    check_uri_scheme(uri)
    if uri.startswith("sqlite:///"):
        path = Path(uri[len("sqlite:///"):])
        d = path.parent
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TrackingUnavailable(f"MLflow store {uri}: cannot create {d}: {exc}") from exc
        if not os.access(d, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
            raise TrackingUnavailable(f"MLflow store {uri}: {d} is not writable")
        return
    if is_database_uri(uri):
        try:
            import sqlalchemy

            args = {"connect_timeout": int(timeout)} if uri.startswith(("postgresql", "mysql")) else {}
            engine = sqlalchemy.create_engine(uri, connect_args=args, poolclass=sqlalchemy.pool.NullPool)
            with engine.connect():
                pass
            engine.dispose()
        except Exception as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise TrackingUnavailable(f"MLflow database {masked(uri)} is unreachable ({first}); start it or "
                                      "unset MLFLOW_TRACKING_URI / tracking.uri") from exc
        return
    if uri.startswith(("http://", "https://")):
        import urllib.error
        import urllib.request

        try:
            with urllib.request.urlopen(uri.rstrip("/") + "/health", timeout=timeout) as resp:
                if resp.status != 200:
                    raise TrackingUnavailable(f"MLflow server {uri} answered {resp.status} on /health")
        except (urllib.error.URLError, OSError) as exc:
            raise TrackingUnavailable(
                f"MLflow server {uri} is unreachable ({exc}); start it or unset MLFLOW_TRACKING_URI / tracking.uri"
            ) from exc


def prepare_store(uri: str, experiment: str, runs_dir: str | Path | None = None, client=None, *,
                  description: str | None = None) -> str:
    """Create the store (tables) and the experiment once, before any job starts; its id.

    The experiment gets ``mlflow.experimentKind`` (opens in MLflow 3's machine-learning view)
    and, when given and none is set yet, the description ``mlflow.note.content``.

    Parameters
    ----------
    uri : str
        The tracking store.
    experiment : str
        The experiment's name.
    runs_dir : str or pathlib.Path, optional
        Where a new SQLite store's artifacts go (``<runs_dir>/mlartifacts/<experiment>``).
    client : mlflow.tracking.MlflowClient, optional
        The client to use (default: :func:`cached_client`).
    description : str, optional
        The experiment's description.
    """
    check_reachable(uri)
    client = client or cached_client(uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        loc = None
        if uri.startswith("sqlite:///"):
            # artifacts next to the store: MLflow's default (./mlruns of the working dir) scatters them
            root = Path(runs_dir) if runs_dir is not None else Path(uri[len("sqlite:///"):]).parent
            loc = (root.resolve() / "mlartifacts" / experiment).as_uri()
        elif is_database_uri(uri) and runs_dir is not None:
            # a database server holds the runs, runs_dir (a shared filesystem on a cluster) the artifacts
            loc = (Path(runs_dir).resolve() / "mlartifacts" / experiment).as_uri()
        tags = {"mlflow.experimentKind": EXPERIMENT_KIND}
        if description:
            tags["mlflow.note.content"] = description
        try:
            return client.create_experiment(experiment, artifact_location=loc, tags=tags)
        except Exception:  # created by a concurrent job in between
            exp = client.get_experiment_by_name(experiment)
            if exp is None:
                raise
    if exp.lifecycle_stage == "deleted":
        client.restore_experiment(exp.experiment_id)
    if exp.tags.get("mlflow.experimentKind") != EXPERIMENT_KIND:
        client.set_experiment_tag(exp.experiment_id, "mlflow.experimentKind", EXPERIMENT_KIND)
    if description and not exp.tags.get("mlflow.note.content"):
        client.set_experiment_tag(exp.experiment_id, "mlflow.note.content", description)
    return exp.experiment_id


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested config → ``{"case.barrier.restitution": "0.6", …}`` (MLflow params).

    Parameters
    ----------
    d : mapping of str to Any
        The nested config.
    prefix : str
        Prepended to every key.
    """
    out: dict[str, str] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            s = json.dumps(v) if isinstance(v, (list, tuple)) else str(v)
            out[key] = s[:6000]
    return out


@lru_cache(maxsize=8)
def git_commit(path: str | Path | None = None) -> str:
    """The checkout's commit (``-dirty`` when tracked files changed), or ``unknown``.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        A folder of the checkout (default: tbexp's own).
    """
    here = Path(path or Path(__file__).resolve().parents[2])
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if out.returncode == 0:
            commit = out.stdout.strip()
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                   capture_output=True, text=True, timeout=5).stdout.strip()
            return commit + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


def retry(fn, *args, attempts: int = 8, **kwargs):
    """Retry a store write on SQLite's 'database is locked' (parallel jobs).

    Parameters
    ----------
    fn : callable
        The store call.
    *args, **kwargs
        Its arguments.
    attempts : int
        The most tries; the delay doubles from 0.05 s up to 2 s.

    Returns
    -------
    Any
        What ``fn`` returns.
    """
    delay = 0.05
    for i in range(attempts):
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # mlflow wraps sqlalchemy errors
            msg = str(exc).lower()
            if i == attempts - 1 or not ("locked" in msg or "busy" in msg):
                raise
            time.sleep(delay)
            delay = min(2.0, delay * 2)
