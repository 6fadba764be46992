"""Tracking: plain data in (:mod:`.base`), MLflow out (:mod:`.mlflow_tracker`); MLflow is imported lazily."""

from ._mlflow import TAG_COMPLETE, TAG_JOB_KEY, TAG_KIND, TAG_OUTCOME, TAG_SUMMARY, TAG_SUPERSEDED, TAG_SWEEP_KEY
from .base import DatasetLog, JobLog, NullTracker, RunLog, Tracker, run_status, sigterm_as_interrupt

__all__ = ["DatasetLog", "JobLog", "NullTracker", "RunLog", "Tracker", "run_status", "sigterm_as_interrupt",
           "MlflowTracker", "tracker_from_config",
           # the tags tbexp sets on its MLflow runs (the experiment package reads and writes them too)
           "TAG_JOB_KEY", "TAG_COMPLETE", "TAG_OUTCOME", "TAG_SUPERSEDED", "TAG_KIND", "TAG_SWEEP_KEY", "TAG_SUMMARY"]


def __getattr__(name):
    if name in ("MlflowTracker", "tracker_from_config"):
        from . import mlflow_tracker

        return getattr(mlflow_tracker, name)
    raise AttributeError(name)
