"""The tracker: the only code that talks to MLflow.

Layout of a study in MLflow (one experiment per study):

    sweep run (multirun only: the comparison across cases, Fig. 4 and its table)
      └─ case run (one per Hydra job)        params: the resolved config, flattened
           ├─ angle run (tags case, theta0_deg; <metric>_mean/_std/_n; tests.csv; figures)
           │    └─ test run (one per test: its metrics, actual release angle, errors)
           └─ … ; artifacts: config.yaml, fig4_<case>.png, angles.csv, tests.csv, curve.csv

Logging is idempotent per job: the case run carries the job's key (a hash of everything
that determines its results); a rerun finds a complete run with that key and reuses it,
an incomplete one (a killed job) is deleted and logged again, so every test is present
exactly once.
"""

from __future__ import annotations

import csv
import io
import json
import os
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

__all__ = [
    "resolve_tracking_uri",
    "default_tracking_uri",
    "prepare_store",
    "check_reachable",
    "Tracker",
    "flatten",
    "git_commit",
    "TrackingUnavailable",
    "tracker_from_config",
]

TAG_JOB_KEY = "tbexp.job_key"
TAG_COMPLETE = "tbexp.complete"
TAG_KIND = "tbexp.kind"
TAG_SWEEP_KEY = "tbexp.sweep_key"
TAG_SUMMARY = "tbexp.summary_key"


class TrackingUnavailable(RuntimeError):
    """The tracking server or store cannot be reached or written."""


def default_tracking_uri(runs_dir: str | Path) -> str:
    return f"sqlite:///{Path(runs_dir).resolve() / 'mlflow.db'}"


def resolve_tracking_uri(tracking_cfg: Mapping[str, Any] | None, runs_dir: str | Path) -> str:
    """``MLFLOW_TRACKING_URI`` if set, else ``tracking.uri``, else ``sqlite:///<runs_dir>/mlflow.db``."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env
    uri = (tracking_cfg or {}).get("uri")
    return uri or default_tracking_uri(runs_dir)


def _client(uri: str):
    from mlflow.tracking import MlflowClient

    return MlflowClient(tracking_uri=uri)


_CLIENTS: dict[str, Any] = {}


def _cached_client(uri: str):
    """One MlflowClient per store and process (opening a SQLite store checks its schema: ~0.3 s)."""
    if uri not in _CLIENTS:
        _CLIENTS[uri] = _client(uri)
    return _CLIENTS[uri]


def check_reachable(uri: str, timeout: float = 10.0) -> None:
    """Raise :class:`TrackingUnavailable` (fast, with the URI) if the store cannot be used."""
    if uri.startswith("sqlite:///"):
        path = Path(uri[len("sqlite:///"):])
        d = path.parent
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise TrackingUnavailable(f"MLflow store {uri}: cannot create {d}: {exc}") from None
        if not os.access(d, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
            raise TrackingUnavailable(f"MLflow store {uri}: {d} is not writable")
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
            ) from None


def prepare_store(uri: str, experiment: str, runs_dir: str | Path | None = None, client=None) -> str:
    """Create the store (tables) and the experiment once, before any job starts; its id."""
    check_reachable(uri)
    client = client or _client(uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is not None:
        if exp.lifecycle_stage == "deleted":
            client.restore_experiment(exp.experiment_id)
        return exp.experiment_id
    loc = None
    if uri.startswith("sqlite:///"):
        # artifacts next to the store: MLflow's default (./mlruns of the working dir) scatters them
        root = Path(runs_dir) if runs_dir is not None else Path(uri[len("sqlite:///"):]).parent
        loc = (root.resolve() / "mlartifacts" / experiment).as_uri()
    try:
        return client.create_experiment(experiment, artifact_location=loc)
    except Exception:  # created by a concurrent job in between
        exp = client.get_experiment_by_name(experiment)
        if exp is None:
            raise
        return exp.experiment_id


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested config → ``{"case.barrier.restitution": "0.6", …}`` (MLflow params)."""
    out: dict[str, str] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            s = json.dumps(v) if isinstance(v, (list, tuple)) else str(v)
            out[key] = s[:6000]
    return out


def git_commit(path: str | Path | None = None) -> str:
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


def _csv(rows: Sequence[Mapping[str, Any]]) -> str:
    if not rows:
        return ""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow(r)
    return buf.getvalue()


def _retry(fn, *args, attempts: int = 8, **kwargs):
    """Retry a store write on SQLite's 'database is locked' (parallel jobs)."""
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


class Tracker:
    """Logs jobs (cases), angles and tests to one MLflow experiment."""

    def __init__(self, uri: str, experiment: str, runs_dir: str | Path | None = None, *, batch_size: int = 900):
        from mlflow.entities import Metric, Param, RunTag

        self._Metric, self._Param, self._RunTag = Metric, Param, RunTag
        os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
        if uri.startswith(("http://", "https://")):
            # fail in seconds, not minutes, when a server goes away mid-sweep (results stay cached)
            os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
            os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "30")
        self.uri = uri
        self.client = _cached_client(uri)
        self.experiment_id = prepare_store(uri, experiment, runs_dir, self.client)
        self.batch_size = max(1, min(1000, int(batch_size)))

    # --- primitives ------------------------------------------------------------------------
    def start_run(self, name: str, tags: Mapping[str, Any], parent: str | None = None) -> str:
        t = {k: str(v) for k, v in tags.items()}
        if parent:
            t["mlflow.parentRunId"] = parent
        run = _retry(self.client.create_run, self.experiment_id, tags=t, run_name=name)
        return run.info.run_id

    def log(self, run_id: str, metrics: Mapping[str, float] | None = None, params: Mapping[str, str] | None = None,
            tags: Mapping[str, Any] | None = None) -> None:
        ts = int(time.time() * 1000)
        ms = [self._Metric(k, float(v), ts, 0) for k, v in (metrics or {}).items()]
        ps = [self._Param(k, str(v)) for k, v in (params or {}).items()]
        tg = [self._RunTag(k, str(v)) for k, v in (tags or {}).items()]
        while ms or ps or tg:
            bp, ps = ps[:100], ps[100:]
            bt, tg = tg[:100], tg[100:]
            room = self.batch_size - len(bp) - len(bt)
            bm, ms = ms[:room], ms[room:]
            _retry(self.client.log_batch, run_id, metrics=bm, params=bp, tags=bt)

    def log_text(self, run_id: str, text: str, name: str) -> None:
        _retry(self.client.log_text, run_id, text, name)

    def log_png(self, run_id: str, png: bytes, name: str, artifact_path: str | None = None) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp) / name
            p.write_bytes(png)
            _retry(self.client.log_artifact, run_id, str(p), artifact_path)

    def log_figure(self, run_id: str, fig, name: str, dpi: int = 110, artifact_path: str | None = None) -> None:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        self.log_png(run_id, buf.getvalue(), name, artifact_path)

    def finish(self, run_id: str, status: str = "FINISHED") -> None:
        _retry(self.client.set_terminated, run_id, status)

    # --- jobs ---------------------------------------------------------------------------------
    def find_job(self, job_key: str) -> list:
        return self.client.search_runs(
            [self.experiment_id], filter_string=f"tags.`{TAG_JOB_KEY}` = '{job_key}'", max_results=100
        )

    def find_sweep(self, sweep_key: str) -> list:
        return self.client.search_runs(
            [self.experiment_id], filter_string=f"tags.`{TAG_SWEEP_KEY}` = '{sweep_key}'", max_results=10,
            order_by=["attributes.start_time DESC"],
        )

    def reopen(self, run_id: str) -> None:
        """Mark a finished run as running again (a resumed sweep)."""
        _retry(self.client.update_run, run_id, status="RUNNING")

    def delete_tree(self, run_id: str) -> None:
        """Delete a run and all its descendants."""
        kids = self.client.search_runs(
            [self.experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{run_id}'", max_results=5000
        )
        for k in kids:
            self.delete_tree(k.info.run_id)
        _retry(self.client.delete_run, run_id)

    def log_job(self, outcome, *, config_yaml: str, parent: str | None = None, figures: Mapping[str, Any] | None = None,
                log_tests: bool = True, force: bool = False, extra_tags: Mapping[str, Any] | None = None,
                extra_params: Mapping[str, Any] | None = None) -> str:
        """Log one case (a Hydra job) with its angles and tests; returns the case run id."""
        study = outcome.study
        key = study.job_key
        for old in self.find_job(key):
            complete = old.data.tags.get(TAG_COMPLETE) == "true"
            same_parent = old.data.tags.get("mlflow.parentRunId") == parent
            if complete and not force and same_parent:
                return old.info.run_id  # already logged exactly once: reuse
            if not complete or same_parent:  # a killed job's remains, or the run being replaced
                self.delete_tree(old.info.run_id)
        c = study.cfg
        tags = {
            TAG_KIND: "case",
            TAG_JOB_KEY: key,
            "case": study.case,
            "source": c["source"].get("name", "simulated"),
            "seed": c.get("seed", 0),
            "git_commit": git_commit(),
            "tbexp.code_version": study.analysis_key.get("code", ""),
            **(extra_tags or {}),
        }
        run_id = self.start_run(study.case, tags, parent)
        self.log(run_id, params={**flatten({k: v for k, v in c.items() if k not in ("hydra",)}),
                                 **{k: str(v) for k, v in (extra_params or {}).items()}})
        self.log_text(run_id, config_yaml, "config.yaml")
        summary = {
            "tests": len(outcome.results),
            "tests_failed": len(outcome.failed),
            "tests_cached": outcome.cached,
        }
        self.log(run_id, metrics=summary)
        by_angle: dict[float, list] = {}
        for r in outcome.results:
            by_angle.setdefault(r.theta0_deg, []).append(r)
        from ..experiment.results import results_table

        for row in outcome.rows:
            ang = row["theta0_deg"]
            tests = sorted(by_angle.get(ang, []), key=lambda r: r.repeat)
            arun = self.start_run(
                f"{study.case} {ang:g}°", {TAG_KIND: "angle", "case": study.case, "theta0_deg": f"{ang:g}"}, run_id
            )
            metrics = {k: v for k, v in row.items() if isinstance(v, (int, float)) and k not in ("theta0_deg",)
                       and v == v}
            self.log(arun, metrics=metrics, params={"theta0_deg": ang, "case": study.case})
            self.log_text(arun, _csv(results_table(tests)), "tests.csv")
            for r in tests:
                for fname, png in r.figures.items():
                    self.log_png(arun, png, f"{fname}_{study.case}_{ang:g}deg.png")
            if log_tests:
                for r in tests:
                    trun = self.start_run(
                        f"{study.case} {ang:g}° #{r.repeat + 1}",
                        {TAG_KIND: "test", "case": study.case, "theta0_deg": f"{ang:g}", "repeat": r.repeat + 1,
                         "ok": str(r.ok).lower(), "tbexp.test_key": r.key,
                         **({"error": "; ".join(f"{k}: {v}" for k, v in r.errors.items())[:4900]} if r.errors else {})},
                        arun,
                    )
                    info = {k: v for k, v in r.info.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
                    self.log(trun, metrics={**r.metrics, **info})
                    if getattr(r, "tracebacks", None):
                        self.log_text(trun, "\n\n".join(r.tracebacks.values()), "traceback.txt")
                    self.finish(trun, "FINISHED" if r.ok else "FAILED")
            self.finish(arun)
        self.log_text(run_id, _csv(outcome.rows), "angles.csv")
        self.log_text(run_id, _csv(results_table(outcome.results)), "tests.csv")
        if outcome.curve:
            self.log_text(run_id, _csv(results_table(outcome.curve)), "curve.csv")
        for name, fig in (figures or {}).items():
            self.log_figure(run_id, fig() if callable(fig) else fig, name)
        self.log(run_id, tags={TAG_COMPLETE: "true"})
        self.finish(run_id)
        return run_id

    # --- reading back ------------------------------------------------------------------------
    def children(self, run_id: str, kind: str | None = None) -> list:
        flt = f"tags.`mlflow.parentRunId` = '{run_id}'"
        if kind:
            flt += f" and tags.`{TAG_KIND}` = '{kind}'"
        return self.client.search_runs([self.experiment_id], filter_string=flt, max_results=50000)

    def read_text(self, run_id: str, name: str) -> str:
        with tempfile.TemporaryDirectory() as tmp:
            return Path(self.client.download_artifacts(run_id, name, tmp)).read_text()


def read_csv_text(text: str) -> list[dict[str, Any]]:
    """Rows of a CSV artifact with numbers parsed."""
    rows = []
    for r in csv.DictReader(io.StringIO(text)):
        out: dict[str, Any] = {}
        for k, v in r.items():
            try:
                out[k] = float(v)
            except (TypeError, ValueError):
                out[k] = v
        rows.append(out)
    return rows


def tracker_from_config(tracking_cfg: Mapping[str, Any], runs_dir: str | Path) -> "Tracker | None":
    """The tracker a ``tracking`` config asks for (``None`` when tracking is disabled)."""
    if not tracking_cfg.get("enabled", True):
        return None
    uri = resolve_tracking_uri(tracking_cfg, runs_dir)
    return Tracker(uri, tracking_cfg.get("experiment", "tbexp"), runs_dir,
                   batch_size=tracking_cfg.get("batch_size", 900))

