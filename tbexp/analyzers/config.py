"""The default ``analyzers.params`` config node: every installed analyzer's parameters.

The structured-config schema (``tbexp.experiment.config.schema``) starts ``analyzers.params`` from
this node, so ``analyzers.params.<name>.<key>=v`` works without ``+`` for every installed
analyzer, plugins included; a misspelt key is still refused by Hydra, and the values are
validated against each analyzer's dataclass before any test runs.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .registry import Registry, registry

__all__ = ["installed_params"]

_SIMPLE = (int, float, bool, str, type(None))


def _config_value(v: Any) -> bool:
    if isinstance(v, (list, tuple)):
        return all(isinstance(x, _SIMPLE) for x in v)
    return isinstance(v, _SIMPLE)


def installed_params(reg: Registry | None = None) -> dict[str, dict[str, Any]]:
    """Analyzer name -> its parameters' defaults, for every installed analyzer with parameters.

    Parameters without a default are ``None`` (set them in the config); defaults the config
    cannot hold (objects) are left out.

    Examples
    --------
    >>> installed_params()["tb_product"]
    {'normalization': 1.75}
    """
    reg = registry() if reg is None else reg
    out: dict[str, dict[str, Any]] = {}
    for name, entry in sorted(reg.primaries().items()):
        cls = getattr(entry.analyzer, "params", None)
        if cls is None or not dataclasses.is_dataclass(cls):
            continue
        node: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            if f.default is not dataclasses.MISSING:
                v = f.default
            elif f.default_factory is not dataclasses.MISSING:
                v = f.default_factory()
            else:
                v = None
            if _config_value(v):
                node[f.name] = list(v) if isinstance(v, tuple) else v
        if node:
            out[name] = node
    return out
