"""The job of one case: its config validated and built into a :class:`Study` (no test runs here).

Everything a test needs is validated before the first test runs (:func:`prepare`): the
whole config (:func:`tbexp.experiment.config.validate.validate_config`), the case model and
source, the analysis plan and, with ``preflight``, the stores.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...analyzers.pipeline import AnalysisPlan
from ...sources.base import TestSpec, make_source
from ..cache.fingerprint import code_version, plugin_versions
from ..config.schema import TbexpConfig, with_defaults

__all__ = ["Study", "prepare", "to_container", "resolve_runs_dir", "DEFAULT_TIMEOUT"]


def to_container(cfg: Any) -> dict:
    """A plain, resolved dict from a DictConfig or mapping.

    Parameters
    ----------
    cfg : omegaconf.DictConfig or mapping
        The config; interpolations are resolved, ``???`` values raise.
    """
    try:
        from omegaconf import OmegaConf

        if OmegaConf.is_config(cfg):
            return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)  # type: ignore[return-value]
    except ImportError:  # pragma: no cover
        pass
    return json.loads(json.dumps(dict(cfg), default=str))


DEFAULT_TIMEOUT = TbexpConfig.timeout  # s per test (record loading + analyzers), when the config does not say


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:32]


@dataclass
class Study:
    """A validated job: config, source, analysis plan and where results go."""

    cfg: dict
    runs_dir: Path
    source: Any
    plan: AnalysisPlan
    analysis_key: dict

    @property
    def case(self) -> str:
        return str(self.cfg["case"]["name"])

    @property
    def timeout(self) -> float | None:
        """Seconds per test (``timeout`` in the config, :data:`DEFAULT_TIMEOUT` if it has none; null: no limit)."""
        return self.cfg.get("timeout", DEFAULT_TIMEOUT)

    def test_key(self, spec: TestSpec) -> str:
        """The cache key of one test: its source fingerprint and the analysis.

        Parameters
        ----------
        spec : TestSpec
            The test.
        """
        return _hash({"source": self.source.fingerprint(spec), "analysis": self.analysis_key})

    @property
    def plan_trusted(self) -> bool:
        """Whether every analyzer of the plan is built in (else each test runs in a child process)."""
        from ...analyzers.registry import is_builtin

        return all(is_builtin(an) for an in self.plan.analyzers)

    @property
    def job_key(self) -> str:
        """Hash of everything that determines this job's results."""
        # the analyzers enter through analysis_key (running ones, resolved parameters, versions)
        keep = {k: v for k, v in self.cfg.items() if k in ("case", "source", "repeats", "seed", "figures")}
        return _hash({"cfg": keep, "analysis": self.analysis_key})


def resolve_runs_dir(cfg: Mapping[str, Any]) -> Path:
    """The absolute ``runs/`` folder: ``runs_dir`` if set, else ``<launch dir>/runs``.

    Parameters
    ----------
    cfg : mapping of str to Any
        The config (its ``runs_dir``).
    """
    rd = cfg.get("runs_dir")
    if rd:
        return Path(rd).expanduser().resolve()
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return (Path(HydraConfig.get().runtime.cwd) / "runs").resolve()
    except Exception:  # pragma: no cover
        pass
    return (Path.cwd() / "runs").resolve()


def prepare(cfg: Any, *, preflight: bool = True) -> Study:
    """Validate a composed config and build the job (no test runs here).

    Everything is checked before any test and any MLflow call: the whole config
    (:func:`~tbexp.experiment.config.validate.validate_config`: every key path, value and range,
    names that become paths), the case model and source, the analysis plan and, with
    ``preflight``, the stores (:func:`~tbexp.tracking.store.preflight`: ``runs_dir`` writable,
    ``mlflow.db`` an MLflow SQLite store).

    Parameters
    ----------
    cfg : omegaconf.DictConfig or mapping
        The composed config of one job.
    preflight : bool
        Whether to check the stores too (off in worker processes and in sweep validation).

    Raises
    ------
    ConfigError
        Naming the offending key, value and allowed range, for anything a test would trip over.
    StoreError
        When ``runs_dir`` is not writable or ``mlflow.db`` is empty, foreign or damaged.
    """
    from ...errors import ConfigError
    from ..config.validate import validate_config

    try:
        c = to_container(cfg)
    except Exception as exc:  # omegaconf: a ??? value, a broken interpolation
        key = getattr(exc, "full_key", None)
        raise ConfigError(f"{key or 'config'}: {str(exc).splitlines()[0]}") from None
    validate_config(c)
    c = with_defaults(c)
    try:
        source = make_source(c["source"], c["case"], repeats=int(c["repeats"]), seed=int(c["seed"]))
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"case/source config: {exc}") from None
    an = c["analyzers"]
    try:
        plan = AnalysisPlan.build(an.get("run"), an.get("params"), disable=an.get("disable") or ())
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"analyzers: {exc}") from None
    analysis_key = {
        "analyzers": plugin_versions(plan),
        "params": {n: repr(p) for n, p in plan.params.items()},
        "code": code_version(),
    }
    study = Study(cfg=c, runs_dir=resolve_runs_dir(c), source=source, plan=plan, analysis_key=analysis_key)
    if preflight:
        from ...tracking.store import preflight as check_stores

        check_stores(study.runs_dir, c.get("tracking"))
    return study
