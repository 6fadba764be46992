"""The experiment framework: configs, runner, results, Hydra callbacks (the edge, not the science).

Four subpackages, each importing only those above it in this list:

``config``
    the structured schema and the one validation pass (:func:`validate_config`);
``cache``
    the result store (:class:`ResultStore`, :class:`TestResult`), the fingerprints in its
    keys, the rerun memo and the per-job locks;
``run``
    the run core: :func:`prepare` a config into a :class:`Study`, :func:`run_study` one case
    over its grid into a :class:`StudyOutcome`;
``jobs``
    the Hydra edge: :func:`run_job` (one job of ``tbexp``), the sweep callback, what is logged.

The names below are imported lazily (``import tbexp.experiment`` costs nothing; the rerun
memo of a cached sweep imports only :mod:`tbexp.experiment.cache.memo`).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

#: public name -> the module that defines it
_NAMES = {
    "register_schemas": "config.schema",
    "TbexpConfig": "config.schema",
    "validate_config": "config.validate",
    "ResultStore": "cache.results",
    "TestResult": "cache.results",
    "aggregate": "cache.results",
    "results_table": "cache.results",
    "Study": "run.study",
    "prepare": "run.study",
    "to_container": "run.study",
    "resolve_runs_dir": "run.study",
    "StudyOutcome": "run.runner",
    "run_study": "run.runner",
    "run_job": "jobs.job",
    "summary_text": "jobs.job",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str) -> Any:
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f"{__name__}.{module}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
