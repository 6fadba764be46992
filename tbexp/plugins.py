"""Entry-point plugins: the one registry mechanism of sources and analyzers.

Modelled on xarray's backend discovery (``xarray/backends/plugins.py``); each kind of plugin
(``tbexp.sources``, ``tbexp.analyzers``) is an entry-point group, and tbexp's own plugins
register through the same group as third-party ones (``pyproject.toml``):

- a plugin that fails to import, or whose object the kind refuses (``check``: not an
  analyzer, parameters that are not a dataclass the config can hold), is skipped with one
  warning naming it; the others load, and asking for it says why (:attr:`PluginRegistry.failed`);
- the same distribution seen twice on ``sys.path`` is one plugin;
- two plugins with the same name warn; the bare name goes to the built-in one (tbexp's),
  else to the first distribution in alphabetical order, and every plugin stays reachable by
  its qualified name ``<distribution>:<name>`` (:meth:`PluginRegistry.primaries`,
  :meth:`PluginRegistry.find`).

The kinds keep their own words (``source.name = 'x': unknown source``, ``unknown analyzer
'x'``) and their own checks; this module knows no kind.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cache
from typing import Any

__all__ = ["BUILTIN_DIST", "Plugin", "PluginRegistry", "Installed", "discover", "distribution_of", "module_of"]

#: the distribution of tbexp's own plugins
BUILTIN_DIST = "tbexp"


def module_of(obj: Any) -> str:
    """The module that defines a plugin object: a class's, a wrapped function's, else its type's."""
    if isinstance(obj, type):
        return getattr(obj, "__module__", "") or ""
    func = getattr(obj, "func", None)
    if func is not None:
        return getattr(func, "__module__", "") or ""
    return getattr(type(obj), "__module__", "") or ""


@cache
def _dist_version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def distribution_of(obj: Any) -> tuple[str, str]:
    """``(distribution, version)`` that provides a plugin object, from its module's top-level package."""
    top = module_of(obj).split(".")[0]
    if top == "tbexp":
        return BUILTIN_DIST, _dist_version(BUILTIN_DIST)
    from importlib.metadata import packages_distributions

    dists = packages_distributions().get(top) or []
    if not dists:
        return top or "unknown", "unknown"
    return dists[0], _dist_version(dists[0])


@dataclass(frozen=True)
class Plugin:
    """One discovered plugin and where it comes from."""

    name: str  # its registered name (the entry point's)
    obj: Any  # what the entry point loaded (checked by its kind)
    value: str  # the entry point's target, "module:attr"
    dist: str  # the distribution that provides it
    dist_version: str = "unknown"

    @property
    def qualified(self) -> str:
        """``<distribution>:<name>``: the name that reaches it even when another has its bare name."""
        return f"{self.dist}:{self.name}"

    @property
    def builtin(self) -> bool:
        """One of tbexp's own plugins (it keeps its bare name in a clash)."""
        return self.dist == BUILTIN_DIST and module_of(self.obj).startswith("tbexp.")


@dataclass
class PluginRegistry:
    """The discovered plugins of one kind, the ones that failed to load, and name resolution."""

    plugins: list[Any] = field(default_factory=list)  # Plugin (or a kind's subclass of it)
    failed: dict[str, str] = field(default_factory=dict)  # entry-point name -> reason

    def primaries(self, disable: Iterable[str] = ()) -> dict[str, Any]:
        """Bare name -> the plugin it refers to (the built-in, else the first distribution), after disabling."""
        off = set(disable)
        by_name: dict[str, list[Plugin]] = {}
        for p in self.plugins:
            if p.name in off or p.qualified in off:
                continue
            by_name.setdefault(p.name, []).append(p)
        return {n: sorted(ps, key=lambda p: (not p.builtin, p.dist, p.value))[0] for n, ps in by_name.items()}

    def duplicates(self) -> dict[str, list[Any]]:
        """Bare name -> its plugins, for every name more than one plugin has."""
        by_name: dict[str, list[Plugin]] = {}
        for p in self.plugins:
            by_name.setdefault(p.name, []).append(p)
        return {n: ps for n, ps in by_name.items() if len(ps) > 1}

    def find(self, key: str) -> Any | None:
        """The plugin of a bare name (its primary) or of a qualified ``dist:name``; ``None`` if there is none."""
        if ":" in key:
            return next((p for p in self.plugins if p.qualified == key), None)
        return self.primaries().get(key)

    def clash_messages(self, kind: str, hint: str = "") -> list[str]:
        """One warning per name that several plugins have: which one the bare name is, how to reach the others."""
        prim = self.primaries()
        out = []
        for name, ps in self.duplicates().items():
            used = prim[name]
            others = " / ".join(repr(p.qualified) for p in ps if p is not used)
            out.append(f"tbexp: {len(ps)} {kind}s are named {name!r}: "
                       f"{', '.join(f'{p.qualified} ({p.value})' for p in ps)}; {name!r} is {used.qualified}, "
                       f"use {others} for the other(s){hint}")
        return out


def discover(group: str, kind: str, check: Callable[[Any, str, str], Any], eps: Iterable[Any] | None = None, *,
             make: Callable[..., Any] = Plugin, warn: bool = True, clash_hint: str = "",
             registry: PluginRegistry | None = None) -> PluginRegistry:
    """Load every plugin of an entry-point group (or of ``eps``) into a registry.

    Parameters
    ----------
    group : str
        The entry-point group (``tbexp.sources``, ``tbexp.analyzers``).
    kind : str
        The plugins' kind in the messages (``source``, ``analyzer``).
    check : callable
        ``check(loaded, name, origin) -> obj``: the plugin object of what the entry point loaded,
        or an exception saying why it is not one (``origin`` names the entry point).
    eps : iterable, optional
        The entry points (default: the installed ones of ``group``).
    make : callable
        Builds a registry's entry: ``make(name, obj, value, dist, dist_version)``.
    warn : bool
        Warn about plugins skipped and names several plugins have.
    clash_hint : str
        Appended to a clash's warning (``", or analyzers.disable=[...]"``).
    registry : PluginRegistry, optional
        The (empty) registry to fill; a new :class:`PluginRegistry` by default.
    """
    if eps is None:
        from importlib.metadata import entry_points

        eps = entry_points(group=group)
    reg = PluginRegistry() if registry is None else registry
    seen: set[tuple[str, str, str]] = set()
    for ep in eps:
        dist_obj = getattr(ep, "dist", None)
        dist = getattr(dist_obj, "name", None) or ""
        if (dist, ep.name, ep.value) in seen:  # the same distribution seen twice on sys.path
            continue
        seen.add((dist, ep.name, ep.value))
        origin = f"{kind} plugin {ep.name!r} ({ep.value}{f', from {dist}' if dist else ''})"
        try:
            obj = check(ep.load(), ep.name, origin)
        except Exception as exc:  # a broken plugin must not stop the others
            reg.failed[ep.name] = f"{type(exc).__name__}: {exc}"
            if warn:
                warnings.warn(f"tbexp: skipping {origin}: {reg.failed[ep.name]}", RuntimeWarning, stacklevel=3)
            continue
        if dist:
            ver = str(getattr(dist_obj, "version", None) or _dist_version(dist))
        else:
            dist, ver = distribution_of(obj)
        reg.plugins.append(make(ep.name, obj, ep.value, dist, ver))
    if warn:
        for msg in reg.clash_messages(kind, clash_hint):
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
    return reg


class Installed:
    """The installed plugins of one kind in this process: discovered on first use, rescanned on ``refresh``.

    Parameters
    ----------
    discover : callable
        ``discover() -> registry`` (the kind's :func:`discover` of its group).
    on_refresh : callable, optional
        Called before a rescan (to drop what was cached from the old registry).
    """

    def __init__(self, discover: Callable[[], Any], on_refresh: Callable[[], None] | None = None):
        self._discover, self._on_refresh = discover, on_refresh
        self._registry: Any = None

    def __call__(self, refresh: bool = False) -> Any:
        if refresh or self._registry is None:
            if self._on_refresh is not None:
                self._on_refresh()
            self._registry = self._discover()
        return self._registry
