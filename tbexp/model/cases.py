"""The shipped cases (``conf/case/*.yaml``) as plain mappings and models."""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any

__all__ = ["conf_dir", "load_case", "case_model", "CASE_NAMES"]

CASE_NAMES = ("case1", "case2", "case3")


def conf_dir() -> Path:
    """The Hydra config folder: ``$TBEXP_CONF`` or the checkout's ``conf/``."""
    env = os.environ.get("TBEXP_CONF")
    if env:
        return Path(env).resolve()
    here = Path(__file__).resolve().parents[2] / "conf"
    if here.is_dir():
        return here
    raise FileNotFoundError(
        "tbexp: config folder not found; set TBEXP_CONF to the project's conf/ directory"
    )


@lru_cache(maxsize=None)
def _read_case(name: str) -> dict:
    import yaml

    path = conf_dir() / "case" / f"{name}.yaml"
    if not path.is_file():
        import difflib

        from ..errors import ConfigError

        known = sorted(p.stem for p in (conf_dir() / "case").glob("*.yaml"))
        close = difflib.get_close_matches(name, known, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ConfigError(f"unknown case {name!r}{hint}: no file {path} (known: {known})")
    with open(path) as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of case parameters")
    return data


def load_case(name: str) -> dict[str, Any]:
    """The case config by name, as a fresh nested dict."""
    import copy

    return copy.deepcopy(_read_case(name))


def case_model(case: Any):
    """A :class:`~tbexp.model.pendulum.PendulumModel` from a case name, mapping or model."""
    from .pendulum import PendulumModel

    if isinstance(case, PendulumModel):
        return case
    if isinstance(case, str):
        case = load_case(case)
    if hasattr(case, "items"):
        try:  # OmegaConf DictConfig
            from omegaconf import OmegaConf

            if OmegaConf.is_config(case):
                case = OmegaConf.to_container(case, resolve=True)
        except ImportError:  # pragma: no cover
            pass
        return PendulumModel.from_config(case)
    raise TypeError(f"case must be a name, a mapping or a PendulumModel, got {type(case).__name__}")
