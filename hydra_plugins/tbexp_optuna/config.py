"""The ``hydra/sweeper=tbexp_optuna`` config (the hydra-optuna-sweeper shape, on current Optuna)."""

from dataclasses import dataclass, field
from typing import Any, Dict, Optional

from hydra.core.config_store import ConfigStore


@dataclass
class TbexpOptunaSweeperConf:
    _target_: str = "hydra_plugins.tbexp_optuna.optuna_sweeper.TbexpOptunaSweeper"
    # any optuna sampler: optuna.samplers.TPESampler, NSGAIISampler, RandomSampler, ...
    sampler: Dict[str, Any] = field(default_factory=lambda: {"_target_": "optuna.samplers.TPESampler", "seed": 0})
    direction: Any = "minimize"  # or maximize, or a list of both for several objectives
    storage: Optional[str] = None  # RDB URL; default sqlite:///<runs_dir>/optuna.db
    study_name: Optional[str] = None  # default tbexp-<study>
    n_trials: int = 20  # the study's total (a rerun resumes up to it)
    n_jobs: int = 1  # trials launched together (the launcher runs them in parallel)
    params: Dict[str, Optional[str]] = field(default_factory=dict)  # null drops a key; key: interval(a, b) | tag(log, interval(a, b)) | choice() | range()
    stale_after: float = 3600.0  # s: a RUNNING trial of another host older than this is requeued
    max_failure_rate: float = 0.0  # fraction of failed trials tolerated
    top_k: int = 5  # best trials whose T-B curves are logged
    figures: bool = True  # history, importances, best curves into the sweep's MLflow run


ConfigStore.instance().store(group="hydra/sweeper", name="tbexp_optuna", node=TbexpOptunaSweeperConf,
                             provider="tbexp")
