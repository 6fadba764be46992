"""Every key of a composed config must be in the structured-config schema.

Hydra's ``+key=value`` adds a key even inside a structured node, so a misspelt
``+case.barrier.restitutoin=0.5`` would run with the default restitution and an unused
extra key. :func:`check_keys` walks the composed config against the schema dataclasses
(:class:`~tbexp.experiment.config.schema.TbexpConfig`) and reports every key the schema does not
know, naming the nearest valid key by its full path. Free-form mappings (``Dict[str, Any]``
fields such as ``analyzers.params``) are not descended into.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError
from ._report import did_you_mean

__all__ = ["check_keys", "unknown_keys"]


def _node_schema(hint: Any) -> type | None:
    """The dataclass of a field's type (``X``, ``Optional[X]``), else None."""
    if dataclasses.is_dataclass(hint):
        return hint
    for arg in typing.get_args(hint):
        if dataclasses.is_dataclass(arg):
            return arg
    return None


def unknown_keys(cfg: Mapping[str, Any], schema: type, prefix: str = "") -> list[str]:
    """One line per key of ``cfg`` (recursively) that ``schema`` does not define."""
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    out = []
    for key in cfg:
        if prefix == "" and key == "hydra":
            continue
        if key not in hints:
            out.append(f"{prefix}{key}: unknown config key{did_you_mean(str(key), names, prefix=prefix)}")
            continue
        sub = _node_schema(hints[key])
        value = cfg[key]
        if prefix == "" and key == "source":  # the selected source's own node (tbexp.sources.registry)
            from ..sources.registry import schema_of

            sub = schema_of(value)
        if sub is not None and isinstance(value, Mapping):
            out.extend(unknown_keys(value, sub, f"{prefix}{key}."))
    return out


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

    if schema is None:
        from ..experiment.config.schema import TbexpConfig

        schema = TbexpConfig
    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=False)
    problems = unknown_keys(cfg, schema)
    if problems:
        raise ConfigError("; ".join(problems))
