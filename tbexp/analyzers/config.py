"""The ``analyzers.params`` config node, built from the installed analyzers' parameter dataclasses.

Hydra validates ``analyzers.params.<name>.<key>=v`` against this node, so the override works
without ``+`` for every installed analyzer, plugins included, and a misspelt key is reported
with its full path before any test runs.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import field, make_dataclass
from typing import Any, Optional

from .registry import Registry, registry

__all__ = ["params_schema", "installed_schema", "omegaconf_type"]

# The schema classes are made at run time from the installed analyzers; they live in this
# module under these names (see __getattr__), so pickle (submitit, process pools) finds them.
_PREFIX = "_Installed"
_CLASSES: dict[str, type] = {}


def _named(cls: type, name: str) -> type:
    cls.__module__, cls.__name__, cls.__qualname__ = __name__, name, name
    _CLASSES[name] = cls
    return cls


def __getattr__(name: str) -> Any:
    if name.startswith(_PREFIX):
        if name not in _CLASSES:
            installed_schema()
        if name in _CLASSES:
            return _CLASSES[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

_SIMPLE = (int, float, bool, str)


def omegaconf_type(tp: Any) -> Any:
    """The closest type OmegaConf accepts: int/float/bool/str, ``Optional`` of those, else ``Any``.

    Examples
    --------
    >>> omegaconf_type(float | None) == Optional[float]
    True
    >>> omegaconf_type(tuple[int, int])
    typing.Any
    """
    if tp in _SIMPLE:
        return tp
    args = typing.get_args(tp)
    if args and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and rest[0] in _SIMPLE:
            return Optional[rest[0]]
    return Any


def _node(cls: type, analyzer_name: str) -> type:
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # unresolvable annotations: every field Any
        hints = {}
    fields = []
    for f in dataclasses.fields(cls):
        tp = omegaconf_type(hints.get(f.name, Any))
        if f.default is not dataclasses.MISSING:
            default = f.default
            if default is not None and not isinstance(default, _SIMPLE):
                tp, default = Any, default
            if default is None and tp in _SIMPLE:
                tp = Optional[tp]
            fields.append((f.name, tp, field(default=default)))
        elif f.default_factory is not dataclasses.MISSING:
            fields.append((f.name, Any, field(default_factory=f.default_factory)))
        else:  # required: null in the config until set
            fields.append((f.name, Optional[tp] if tp in _SIMPLE else Any, field(default=None)))
    return _named(make_dataclass(f"{cls.__name__}Node", fields), f"{_PREFIX}Params_{analyzer_name}")


def params_schema(reg: Registry | None = None) -> type:
    """A dataclass with one field per installed analyzer (bare names) holding its parameters."""
    reg = registry() if reg is None else reg
    fields = []
    for name, entry in sorted(reg.primaries().items()):
        cls = getattr(entry.analyzer, "params", None)
        if cls is None or not dataclasses.is_dataclass(cls) or not dataclasses.fields(cls):
            continue
        node = _node(cls, name)
        fields.append((name, node, field(default_factory=node)))
    return _named(make_dataclass("AnalyzerParamsConfig", fields), f"{_PREFIX}Params")


def installed_schema() -> type:
    """``TbexpConfig`` whose ``analyzers.params`` has a typed node per installed analyzer."""
    from ..experiment.schema import AnalyzersConfig, TbexpConfig

    params = params_schema()
    analyzers = _named(make_dataclass("AnalyzersConfig", [("params", params, field(default_factory=params))],
                                      bases=(AnalyzersConfig,)), f"{_PREFIX}AnalyzersConfig")
    from omegaconf import MISSING

    return _named(make_dataclass("TbexpConfig", [("analyzers", analyzers, field(default=MISSING))],
                                 bases=(TbexpConfig,)), f"{_PREFIX}TbexpConfig")
