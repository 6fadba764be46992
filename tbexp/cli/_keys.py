"""Every key of a composed config must be in the structured-config schema.

Hydra's ``+key=value`` adds a key even inside a structured node, so a misspelt
``+case.barrier.restitutoin=0.5`` would run with the default restitution and an unused
extra key. :func:`check_keys` reports every key the schema does not know, naming the nearest
valid key by its full path: the walk is the validation's own
(:func:`tbexp.experiment.config.validate.unknown_key_paths`); this module words it for the
command line, all in one line.
"""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError
from ._report import did_you_mean

__all__ = ["check_keys", "unknown_keys"]


def unknown_keys(cfg: Any, schema: type | None = None) -> list[str]:
    """One line per key of ``cfg`` (recursively) that ``schema`` (default: the whole config's) does not define."""
    from ..experiment.config.schema import TbexpConfig
    from ..experiment.config.validate import unknown_key_paths

    return [f"{prefix}{key}: unknown config key{did_you_mean(key, known, prefix=prefix)}"
            for prefix, key, known in unknown_key_paths(cfg, schema or TbexpConfig)]


def check_keys(cfg: Any, schema: type | None = None) -> None:
    """Raise :class:`~tbexp.errors.ConfigError` listing the keys ``schema`` does not know.

    Examples
    --------
    >>> from tbexp.cli._keys import check_keys
    >>> check_keys({"repeats": 2, "seed": 0})
    >>> try:
    ...     check_keys({"case": {"barrier": {"restitutoin": 0.5}}})
    ... except ValueError as exc:
    ...     print(exc)
    case.barrier.restitutoin: unknown config key (did you mean case.barrier.restitution?)
    """
    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=False)
    problems = unknown_keys(cfg, schema)
    if problems:
        raise ConfigError("; ".join(problems))
