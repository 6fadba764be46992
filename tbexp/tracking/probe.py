"""Read-only look-ups in an MLflow SQLite store without importing MLflow.

A cached rerun asks three questions of the store — does the experiment exist (with its kind
tag)? is this job already logged complete under this parent? is this sweep's summary already
there? — and, when the answers are yes, writes nothing. Importing MLflow and opening its
SQLAlchemy store costs more than a whole cached job, so these questions are answered here
with the standard library's ``sqlite3`` on MLflow's tables (``experiments``,
``experiment_tags``, ``runs``, ``tags``), opened read-only. Any failure (no file yet, a
locked database, another schema) answers "unknown" (``None``) and the caller asks MLflow.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

__all__ = ["SqliteProbe"]


class SqliteProbe:
    """Read-only queries on the store behind a ``sqlite:///`` URI."""

    def __init__(self, uri: str):
        self.path = Path(uri[len("sqlite:///"):])

    def _query(self, sql: str, args: tuple = ()) -> list[tuple] | None:
        if not self.path.is_file():
            return None
        try:
            con = sqlite3.connect(f"file:{self.path}?mode=ro", uri=True, timeout=2.0)
            try:
                return con.execute(sql, args).fetchall()
            finally:
                con.close()
        except sqlite3.Error:
            return None

    def experiment(self, name: str) -> tuple[str, dict[str, str]] | None:
        """``(experiment_id, tags)`` of an active experiment, or ``None`` (absent or unknown).

        Parameters
        ----------
        name : str
            The experiment's name.
        """
        rows = self._query("SELECT experiment_id FROM experiments WHERE name = ? AND lifecycle_stage = 'active'",
                           (name,))
        if not rows:
            return None
        eid = str(rows[0][0])
        tags = self._query("SELECT key, value FROM experiment_tags WHERE experiment_id = ?", (rows[0][0],))
        return (eid, dict(tags)) if tags is not None else None

    def complete_job(self, experiment_id: str, job_key: str, parent: str | None) -> str | None:
        """The run id of an active, complete case run with this job key under ``parent``.

        Parameters
        ----------
        experiment_id : str
            The experiment.
        job_key : str
            The job's key.
        parent : str or None
            The sweep run the job must be under (``None``: top level).
        """
        rows = self._query(
            "SELECT r.run_uuid, p.value FROM runs r "
            "JOIN tags k ON k.run_uuid = r.run_uuid AND k.key = 'tbexp.job_key' AND k.value = ? "
            "JOIN tags c ON c.run_uuid = r.run_uuid AND c.key = 'tbexp.complete' AND c.value = 'true' "
            "LEFT JOIN tags p ON p.run_uuid = r.run_uuid AND p.key = 'mlflow.parentRunId' "
            "WHERE r.experiment_id = ? AND r.lifecycle_stage = 'active'",
            (job_key, int(experiment_id)))
        for rid, par in rows or []:
            if par == parent:
                return rid
        return None

    def sweep(self, experiment_id: str, sweep_key: str) -> str | None:
        """The newest active sweep run with this key.

        Parameters
        ----------
        experiment_id : str
            The experiment.
        sweep_key : str
            The sweep's key.
        """
        rows = self._query(
            "SELECT r.run_uuid FROM runs r JOIN tags k ON k.run_uuid = r.run_uuid AND k.key = 'tbexp.sweep_key' "
            "AND k.value = ? WHERE r.experiment_id = ? AND r.lifecycle_stage = 'active' ORDER BY r.start_time DESC",
            (sweep_key, int(experiment_id)))
        return rows[0][0] if rows else None

    def run(self, run_id: str) -> tuple[str, dict[str, str]] | None:
        """``(status, tags)`` of a run, or ``None``.

        Parameters
        ----------
        run_id : str
            The run.
        """
        st = self._query("SELECT status FROM runs WHERE run_uuid = ?", (run_id,))
        tags = self._query("SELECT key, value FROM tags WHERE run_uuid = ?", (run_id,))
        if not st or tags is None:
            return None
        return st[0][0], dict(tags)
