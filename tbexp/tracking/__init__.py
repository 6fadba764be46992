"""Tracking: plain data in (:mod:`.base`), MLflow out (:mod:`.mlflow_tracker`); MLflow is imported lazily."""

from .base import DatasetLog, JobLog, NullTracker, RunLog, Tracker, run_status, sigterm_as_interrupt

__all__ = ["DatasetLog", "JobLog", "NullTracker", "RunLog", "Tracker", "run_status", "sigterm_as_interrupt",
           "MlflowTracker", "tracker_from_config"]


def __getattr__(name):
    if name in ("MlflowTracker", "tracker_from_config"):
        from . import mlflow_tracker

        return getattr(mlflow_tracker, name)
    raise AttributeError(name)
