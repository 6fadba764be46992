"""Source discovery through the ``tbexp.sources`` entry-point group, and each source's schema.

Built-in sources register through the same group as third-party ones (``pyproject.toml``).
A source class names its parameter dataclass in ``params`` (as an analyzer does); from it

- :func:`config_node` generates the structured-config node stored as
  ``schema/source/<name>`` (and as ``source/<name>`` for a source that ships no YAML), so
  Hydra refuses ``source.duraton=30`` or ``source.duration=abc`` while composing;
- :func:`build_params` turns any mapping (a composed config, a dict given to
  :func:`~tbexp.experiment.run.study.prepare`) into an instance, with one-line errors naming
  ``source.<key>`` and the nearest valid key; :func:`make_source` builds the source with it.

Discovery is :mod:`tbexp.plugins`' (the analyzers' too): a plugin that fails to import is
skipped with one warning naming it, and asking for it then says why; two sources with one name
warn, the bare name selects the built-in one (else the first distribution in alphabetical
order) and ``source.name=<distribution>:<name>`` the other.

Examples
--------
>>> build_params("simulated", {"duration": 30}).duration
30.0
>>> build_params("simulated", {"duraton": 30})
Traceback (most recent call last):
...
tbexp.errors.ConfigError: source.duraton: unknown config key (did you mean source.duration?)
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from ..errors import ConfigError
from ..plugins import Installed, Plugin, PluginRegistry
from ..plugins import discover as _discover

__all__ = ["GROUP", "SourceEntry", "SourceRegistry", "registry", "discover", "get_source", "params_class",
           "config_node", "schema_of", "build_params", "make_source", "register_source_schemas"]

GROUP = "tbexp.sources"


@dataclass(frozen=True)
class NoSourceParams:
    """For a source without parameters (only ``source.name``)."""


@dataclass(frozen=True)
class SourceEntry(Plugin):
    """One discovered source class and where it comes from (a :class:`~tbexp.plugins.Plugin`)."""

    @property
    def cls(self) -> Any:
        return self.obj

    @property
    def params(self) -> type:
        return params_class(self.obj)


@dataclass
class SourceRegistry(PluginRegistry):
    """The discovered sources and the ones that failed to import."""

    @property
    def entries(self) -> dict[str, SourceEntry]:
        """Bare name -> the source it selects (of several with one name: the built-in, else the first
        distribution in alphabetical order; the others are reached by ``<distribution>:<name>``)."""
        return self.primaries()

    def get(self, name: Any) -> SourceEntry:
        """The entry of a bare or qualified (``dist:name``) ``name``, or a :class:`ConfigError` naming ``source.name``."""
        name = str(name)
        found = self.find(name)
        if found is not None:
            return found
        if name.split(":")[-1] in self.failed:
            reason = self.failed[name.split(":")[-1]]
            raise ConfigError(f"source.name = {name!r}: the source plugin failed to import: {reason}")
        close = difflib.get_close_matches(name, sorted(self.entries), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"source.name = {name!r}: unknown source{hint}; installed: {', '.join(sorted(self.entries))}")


def params_class(cls: Any) -> type:
    """The parameter dataclass of a source class (``cls.params``; none: no parameters)."""
    p = getattr(cls, "params", None)
    if p is None:
        return NoSourceParams
    if not (isinstance(p, type) and dataclasses.is_dataclass(p)):
        raise TypeError(f"source {getattr(cls, 'name', cls)!r}: params must be a dataclass type, got {p!r}")
    return p


def _check(cls: Any, name: str, origin: str) -> Any:
    from omegaconf import OmegaConf

    OmegaConf.structured(_twin(params_class(cls), name))  # a config node can be made of its params
    return cls


def discover(eps=None, *, warn: bool = True) -> SourceRegistry:
    """Load every source class of the entry-point group (or of ``eps``) into a registry
    (:func:`tbexp.plugins.discover`: the mechanism the analyzers use too)."""
    reg = _discover(GROUP, "source", _check, eps, make=SourceEntry, warn=warn, registry=SourceRegistry())
    assert isinstance(reg, SourceRegistry)
    return reg


def _forget_nodes() -> None:
    """Drop the config nodes made of the old registry's params (a rescan may bring other classes)."""
    _twin.cache_clear()


_INSTALLED = Installed(discover, on_refresh=_forget_nodes)  # the registry of this process


def registry(refresh: bool = False) -> SourceRegistry:
    """The installed sources (discovered once per process; ``refresh=True`` rescans)."""
    return _INSTALLED(refresh)


def get_source(name: str) -> Any:
    """The installed source class of ``name``."""
    return registry().get(name).cls


def _entry(source: Any) -> tuple[str, type]:
    """``(name, params dataclass)`` of a source name, a source class or a params dataclass."""
    if isinstance(source, str):
        e = registry().get(source)
        return e.name, e.params
    if dataclasses.is_dataclass(source) and isinstance(source, type) and not hasattr(source, "tests"):
        return "", source
    return str(getattr(source, "name", "")), params_class(source)


# --- the structured-config node ----------------------------------------------------------
@cache
def _twin(cls: type, name: str | None = None) -> type:
    """A mutable copy of a (possibly frozen) params dataclass, nested ones too, for OmegaConf."""
    hints = typing.get_type_hints(cls)
    fields: list[tuple] = [("name", str, field(default=name))] if name is not None else []
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            sub = _twin(hint)
            fields.append((f.name, sub, field(default_factory=sub)))
            continue
        kw: dict[str, Any] = {}
        if f.default is not dataclasses.MISSING:
            kw["default"] = list(f.default) if isinstance(f.default, tuple) else f.default
        elif f.default_factory is not dataclasses.MISSING:
            kw["default_factory"] = f.default_factory
        fields.append((f.name, hint, field(**kw)))
    node = dataclasses.make_dataclass(f"{cls.__name__}Node", fields, kw_only=True)
    node.__module__ = cls.__module__
    return node


def config_node(source: Any) -> type:
    """The structured-config dataclass of a source: ``name`` plus the fields of its params.

    Examples
    --------
    >>> from omegaconf import OmegaConf
    >>> OmegaConf.structured(config_node("csv")).unsettled
    'warn'
    """
    name, cls = _entry(source)
    return _twin(cls, name)


def schema_of(source_cfg: Any) -> type | None:
    """The node dataclass of the source a config mapping names (``None``: no such source)."""
    if not isinstance(source_cfg, Mapping):
        return None
    key = str(source_cfg.get("name", "simulated"))
    return None if registry().find(key) is None else config_node(key)


# --- a mapping -> a params instance --------------------------------------------------------
def _fields(object_type: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(object_type)] if dataclasses.is_dataclass(object_type) else []


def _hydra_problem(exc: Exception, where: str) -> str:
    from omegaconf.errors import ConfigKeyError

    key = str(getattr(exc, "full_key", "") or "")
    path = f"{where}.{key}" if key else where
    if isinstance(exc, ConfigKeyError):
        parent, _, leaf = path.rpartition(".")
        close = difflib.get_close_matches(leaf, _fields(getattr(exc, "object_type", None)), n=1, cutoff=0.6)
        hint = f" (did you mean {parent}.{close[0]}?)" if close else ""
        listing = "" if close else f"; valid keys here: {', '.join(_fields(getattr(exc, 'object_type', None)))}"
        return f"{path}: unknown config key{hint}{listing}"
    msg = getattr(exc, "msg", None) or str(exc)
    return f"{path}: {str(msg).splitlines()[0]}"


def _instantiate(cls: type, data: Mapping[str, Any], where: str) -> Any:
    hints = typing.get_type_hints(cls)
    kw = dict(data)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(kw.get(f.name), Mapping):
            kw[f.name] = _instantiate(hint, kw[f.name], f"{where}.{f.name}")
    try:
        return cls(**kw)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        for name in _fields(cls):  # "solver must be …" / "render.x: unknown key": name the key
            if msg.startswith((f"{name}.", f"{name}:")):
                raise ConfigError(f"{where}.{msg}") from exc
            if msg.startswith(f"{name} "):
                raise ConfigError(f"{where}.{name}: {msg}") from exc
        raise ConfigError(f"{where}: {msg}") from exc


def build_params(source: Any, cfg: Mapping[str, Any] | None, *, where: str = "source") -> Any:
    """The params dataclass instance of ``source`` from a config mapping.

    Parameters
    ----------
    source : str or type
        A source name (looked up in the registry), a source class or its params dataclass.
    cfg : mapping or None
        The source's config; ``name`` is ignored, missing keys take the dataclass defaults.
    where : str
        The key path of ``cfg`` in the whole config (for the messages).

    Returns
    -------
    The params instance (types converted as Hydra converts them: ``"30"`` → ``30.0``).

    Raises
    ------
    ConfigError
        One line naming the key: an unknown key (with the nearest valid key), a wrong type,
        a missing required value, or what the dataclass's ``__post_init__`` refused.
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    name, cls = _entry(source)
    values = {k: v for k, v in dict(cfg or {}).items() if k != "name"}
    try:
        merged = OmegaConf.merge(OmegaConf.structured(_twin(cls)), values)
    except OmegaConfBaseException as exc:
        raise ConfigError(_hydra_problem(exc, where)) from exc
    missing = sorted(OmegaConf.missing_keys(merged))
    if missing:
        raise ConfigError(f"{where}.{missing[0]}: missing value" + (f" (required for source={name})" if name else ""))
    data = OmegaConf.to_container(merged, resolve=True)
    assert isinstance(data, dict)  # a structured node's container is a dict
    return _instantiate(cls, {str(k): v for k, v in data.items()}, where)


def make_source(source_cfg: Mapping[str, Any], case_cfg: Mapping[str, Any], *, repeats: int, seed: int) -> Any:
    """Build the source named ``source_cfg['name']``, found only through the registry.

    The source receives ``source_cfg`` validated and completed: its name plus every field of
    its params dataclass (the defaults filled in).
    """
    key = str(source_cfg.get("name", "simulated"))
    entry = registry().get(key)
    params = build_params(key, source_cfg)
    full = {"name": entry.name, **dataclasses.asdict(params)}
    return entry.cls(source_cfg=full, case_cfg=dict(case_cfg), repeats=int(repeats), seed=int(seed))


def register_source_schemas(cs: Any, shipped: set[str] | frozenset = frozenset()) -> None:
    """Store ``schema/source/<name>`` for every installed source (and ``source/<name>`` when
    ``conf/source/<name>.yaml`` is not among ``shipped``: ``source=<name>`` then works as is).

    A shipped ``conf/source/<name>.yaml`` extends its node: ``defaults: [/schema/source@_here_: <name>, _self_]``.
    """
    from omegaconf import OmegaConf

    for name in sorted(registry().entries):
        node = OmegaConf.structured(config_node(name))
        cs.store(group="schema/source", name=name, node=node)
        if name not in shipped:
            cs.store(group="source", name=name, node=node)
