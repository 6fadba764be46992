"""A basic-sweeper multirun's jobs validated before its sweep run or store is created.

:func:`validate_sweep` composes each job's config the way Hydra will and prepares it
(:func:`tbexp.experiment.run.study.prepare`); :func:`compose_once` makes Hydra compose each
job's config once instead of three times.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ...errors import ConfigError

SWEEP_INVALID_ENV = "TBEXP_SWEEP_INVALID"  # the problems of a multirun's jobs, found before it started

__all__ = ["validate_sweep", "sweep_jobs", "compose_once", "SWEEP_INVALID_ENV"]


def validate_sweep(config: Any, limit: int = 64) -> None:
    """Validate the jobs of a basic-sweeper multirun before its sweep run or store is created.

    Composes each job's config the way Hydra will (up to ``limit`` jobs; the rest are checked
    when they start) and runs :func:`~tbexp.experiment.run.study.prepare` on it without touching
    any store. Other sweepers (Optuna) choose their jobs as they go: nothing to check ahead.

    Parameters
    ----------
    config : omegaconf.DictConfig
        The multirun's primary config (with its ``hydra`` node).
    limit : int
        The most jobs composed ahead.

    Raises
    ------
    ConfigError
        ``job <n> (<overrides>): <problem>``, one line per problem of every bad job.
    """
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf, open_dict

    from ..run.study import prepare

    if not str(OmegaConf.select(config, "hydra.sweeper._target_") or "").endswith("BasicSweeper"):
        return
    gh = GlobalHydra.instance()
    if not gh.is_initialized():
        return
    from hydra.core.override_parser.overrides_parser import OverridesParser

    loader = gh.config_loader()
    compose_once(loader, limit)
    params = OmegaConf.select(config, "hydra.sweeper.params") or {}
    args = [f"{k}={v}" for k, v in params.items()] + list(config.hydra.overrides.task)
    jobs = sweep_jobs(OverridesParser.create(config_loader=loader).parse_overrides(args))
    problems: list[str] = []
    for i, overrides in enumerate(jobs[:limit]):
        try:
            job = loader.load_sweep_config(config, list(overrides))
            with open_dict(job):
                job.pop("hydra", None)
            prepare(job, preflight=False)
        except ConfigError as exc:
            problems.extend(f"job {i} ({' '.join(overrides)}): {line}" for line in str(exc).splitlines())
        except Exception:  # noqa: BLE001 - anything else is the job's own error, reported when it runs
            continue
    if problems:
        raise ConfigError("\n".join(problems))


def sweep_jobs(overrides: Sequence[Any]) -> list[list[str]]:
    """Each job's overrides of a basic-sweeper multirun, in the order Hydra launches them.

    What Hydra's ``BasicSweeper.split_arguments`` (a private module) computes, through the
    public ``Override`` API: the cartesian product of every discrete sweep's values, with the
    plain overrides in every job (``tests/test_config_schema.py`` compares the two).

    Parameters
    ----------
    overrides : sequence of hydra.core.override_parser.types.Override
        The parsed command-line overrides.

    Raises
    ------
    ConfigError
        A range or interval sweep (the basic sweeper runs discrete sweeps only).
    """
    import itertools

    lists: list[list[str]] = []
    for o in overrides:
        key = o.get_key_element()
        if not o.is_sweep_override():
            lists.append([f"{key}={o.get_value_element_as_str()}"])
        elif o.is_discrete_sweep():
            lists.append([f"{key}={v}" for v in o.sweep_string_iterator()])
        else:
            raise ConfigError(f"{key}: {o.value_type.name.lower().replace('_', ' ')} needs a sweeper that samples it "
                              "(e.g. hydra/sweeper=tbexp_optuna); the basic sweeper runs discrete values only")
    return [list(job) for job in itertools.product(*lists)]


def compose_once(loader: Any, limit: int = 64) -> None:
    """Make Hydra compose each job's config of a multirun once instead of three times.

    A basic-sweeper multirun composes every job's config in :func:`validate_sweep`, again
    when the sweeper checks its batch (``validate_batch_is_legal``) and again when the
    launcher runs the job: 0.3–0.5 s each on a loaded 2-core machine, most of a cached
    rerun's wall time. The composition depends only on the primary config and the job's
    overrides, so ``loader.load_sweep_config`` is memoised on those (up to ``limit``
    configs), returning a deep copy each time (the launcher writes into it).

    Parameters
    ----------
    loader : hydra.core.config_loader.ConfigLoader
        The loader of this Hydra run (``GlobalHydra.instance().config_loader()``).
    limit : int
        The most compositions kept.
    """
    import copy

    if getattr(loader, "_tbexp_compose_once", False):
        return
    compose = loader.load_sweep_config
    memo: dict[tuple, tuple[Any, Any]] = {}

    def load_sweep_config(master_config: Any, sweep_overrides: list[str]) -> Any:
        key = (id(master_config), tuple(sweep_overrides))
        hit = memo.get(key)
        if hit is None or hit[0] is not master_config:
            cfg = compose(master_config, sweep_overrides)
            if len(memo) < limit:
                memo[key] = (master_config, cfg)
            return copy.deepcopy(cfg)
        return copy.deepcopy(hit[1])

    loader.load_sweep_config = load_sweep_config
    loader._tbexp_compose_once = True
