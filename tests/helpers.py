"""Helpers shared by the framework tests: composing the real Hydra config."""

from __future__ import annotations

import os
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from tbexp.experiment.schema import register_schemas
from tbexp.model.cases import conf_dir

SMALL = [
    "repeats=2",
    "source.duration=40",
    "figures.curve_points=3",
    "progress=false",
]


def compose_cfg(overrides=(), *, runs_dir: Path | None = None, config_dir: Path | None = None):
    """The composed, schema-validated config (what the `tbexp` app receives)."""
    register_schemas()
    GlobalHydra.instance().clear()
    ov = list(overrides)
    if runs_dir is not None:
        ov.append(f"runs_dir={runs_dir}")
    with initialize_config_dir(config_dir=str(config_dir or conf_dir()), version_base=None):
        return compose(config_name="config", overrides=ov)


def subprocess_env(**extra) -> dict:
    """The environment for a `tbexp` subprocess: no MLFLOW_TRACKING_URI from outside, plus ``extra``."""
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(extra)
    return env


def cached_count(runs: Path) -> int:
    """How many tests the result cache under ``runs`` holds."""
    return len(list((runs / "cache" / "tests").glob("*/*/result.json")))
