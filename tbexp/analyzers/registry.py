"""Analyzer discovery through the ``tbexp.analyzers`` entry-point group.

Built-in analyzers register through the same group as third-party ones (see
``pyproject.toml``), the way xarray discovers its backends (``xarray/backends/plugins.py``),
through the one mechanism of :mod:`tbexp.plugins` (the sources' too):

- a plugin that fails to import is skipped with one warning naming it; asking for it later
  says ``failed to import: <reason>``;
- two analyzers with the same name warn; the bare name goes to the built-in one (else to the
  first distribution in alphabetical order) and every analyzer stays reachable by its
  qualified name ``<distribution>:<name>``;
- ``analyzers.disable=[name, …]`` (bare or qualified names) switches analyzers off.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..plugins import BUILTIN_DIST, Installed, Plugin, PluginRegistry, module_of
from ..plugins import discover as _discover
from ..plugins import distribution_of as _plugin_distribution

__all__ = [
    "GROUP",
    "Entry",
    "Registry",
    "registry",
    "available_analyzers",
    "get_analyzer",
    "load_analyzers",
    "discover",
    "check_analyzer",
    "distribution_of",
    "is_builtin",
]

GROUP = "tbexp.analyzers"


def check_analyzer(obj: Any, origin: str) -> Any:
    """Return an analyzer object from an entry point's target, or raise TypeError."""
    if isinstance(obj, type):
        obj = obj()
    missing = [a for a in ("name", "requires", "params", "version") if not hasattr(obj, a)]
    if missing or not callable(obj):
        raise TypeError(f"{origin}: not an analyzer (missing {missing or ['__call__']})")
    if not isinstance(obj.name, str) or not obj.name or ":" in obj.name or "." in obj.name:
        raise TypeError(f"{origin}: analyzer name must be a non-empty string without ':' or '.', got {obj.name!r}")
    return obj


def is_builtin(an: Any) -> bool:
    """Whether an analyzer is one of tbexp's own (its metrics keep their flat names)."""
    return module_of(an).startswith("tbexp.analyzers.")


def distribution_of(an: Any) -> tuple[str, str]:
    """``(distribution, version)`` that provides an analyzer, from its module's top-level package."""
    return _plugin_distribution(an)


@dataclass(frozen=True)
class Entry(Plugin):
    """One discovered analyzer and where it comes from (a :class:`~tbexp.plugins.Plugin`)."""

    @property
    def analyzer(self) -> Any:
        return self.obj

    @property
    def builtin(self) -> bool:
        return self.dist == BUILTIN_DIST and is_builtin(self.obj)


def _entry(name: str, an: Any, value: str, dist: str, dist_version: str) -> Entry:
    return Entry(an.name, an, value, dist, dist_version)  # an analyzer is named by its ``name``


@dataclass
class Registry(PluginRegistry):
    """The discovered analyzers, the ones that failed to import, and name resolution."""

    @property
    def entries(self) -> list[Entry]:
        """Every analyzer found (several may share a bare name)."""
        return self.plugins

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> Registry:
        """A registry of ready analyzer objects (tests, ``tbexp.testing``)."""
        out = []
        for key, an in table.items():
            dist, ver = distribution_of(an)
            if ":" in key:
                dist = key.split(":", 1)[0]
            out.append(Entry(an.name, an, module_of(an), dist, ver))
        return cls(plugins=out)

    def table(self, disable: Iterable[str] = ()) -> dict[str, Any]:
        return {n: e.analyzer for n, e in self.primaries(disable).items()}

    def resolve(self, key: str, disable: Iterable[str] = (), required_by: str | None = None) -> tuple[str, Entry]:
        """``(plan key, entry)`` of a bare or qualified name, or a :class:`ConfigError` saying why not."""
        off = set(disable)
        via = f" (required by {required_by!r})" if required_by else ""
        prim = self.primaries(off)
        if ":" in key:
            e: Entry | None = self.find(key)
            if e is not None:
                if key in off or e.name in off:
                    raise ConfigError(f"analyzer {key!r}{via} is disabled (analyzers.disable)")
                name = e.name
                return (name if prim.get(name) is e else key), e
        elif key in prim:
            return key, prim[key]
        elif any(e.name == key for e in self.entries):
            raise ConfigError(f"analyzer {key!r}{via} is disabled (analyzers.disable)")
        name = key.split(":")[-1]
        if name in self.failed:
            raise ConfigError(f"analyzer {key!r}{via} failed to import: {self.failed[name]}")
        known = sorted(prim) + sorted(e.qualified for e in self.entries)
        raise ConfigError(f"unknown analyzer {key!r}{via}; installed: {sorted(set(known))}")


def _check(obj: Any, name: str, origin: str) -> Any:
    return check_analyzer(obj, origin)


def discover(eps=None, *, warn: bool = True) -> Registry:
    """Load every analyzer of the entry-point group (or of ``eps``) into a :class:`Registry`
    (:func:`tbexp.plugins.discover`: the mechanism the sources use too)."""
    reg = _discover(GROUP, "analyzer", _check, eps, make=_entry, warn=warn,
                    clash_hint=", or analyzers.disable=[...]", registry=Registry())
    assert isinstance(reg, Registry)
    return reg


def load_analyzers(eps=None) -> dict[str, Any]:
    """Load every analyzer of the entry-point group (or of ``eps``): bare name -> analyzer."""
    return discover(eps).table()


_INSTALLED = Installed(discover)  # the registry of this process


def registry(refresh: bool = False) -> Registry:
    """The installed analyzers (discovered once per process; ``refresh=True`` rescans)."""
    return _INSTALLED(refresh)


def available_analyzers(refresh: bool = False) -> dict[str, Any]:
    """The installed analyzers by bare name (cached; ``refresh=True`` rescans the entry points)."""
    return registry(refresh).table()


def get_analyzer(name: str) -> Any:
    """The installed analyzer of a bare or qualified name."""
    return registry().resolve(name)[1].analyzer
