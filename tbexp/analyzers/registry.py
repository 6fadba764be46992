"""Analyzer discovery through the ``tbexp.analyzers`` entry-point group.

Built-in analyzers register through the same group as third-party ones (see
``pyproject.toml``), the way xarray discovers its backends (``xarray/backends/plugins.py``):

- a plugin that fails to import is skipped with one warning naming it; asking for it later
  says ``failed to import: <reason>``;
- two analyzers with the same name warn; the bare name goes to the built-in one (else to the
  first distribution in alphabetical order) and every analyzer stays reachable by its
  qualified name ``<distribution>:<name>``;
- ``analyzers.disable=[name, …]`` (bare or qualified names) switches analyzers off.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache, lru_cache
from importlib.metadata import entry_points
from typing import Any

from ..errors import ConfigError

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
BUILTIN_DIST = "tbexp"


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


def _module_of(an: Any) -> str:
    func = getattr(an, "func", None)
    if func is not None:
        return getattr(func, "__module__", "") or ""
    return getattr(type(an), "__module__", "") or ""


def is_builtin(an: Any) -> bool:
    """Whether an analyzer is one of tbexp's own (its metrics keep their flat names)."""
    return _module_of(an).startswith("tbexp.analyzers.")


@cache
def _dist_version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def distribution_of(an: Any) -> tuple[str, str]:
    """``(distribution, version)`` that provides an analyzer, from its module's top-level package."""
    if is_builtin(an):
        return BUILTIN_DIST, _dist_version(BUILTIN_DIST)
    from importlib.metadata import packages_distributions

    top = _module_of(an).split(".")[0]
    dists = packages_distributions().get(top) or []
    if not dists:
        return top or "unknown", "unknown"
    return dists[0], _dist_version(dists[0])


@dataclass(frozen=True)
class Entry:
    """One discovered analyzer and where it comes from."""

    name: str  # the analyzer's registered name
    analyzer: Any
    value: str  # the entry point's target, "module:attr"
    dist: str  # distribution name
    dist_version: str

    @property
    def qualified(self) -> str:
        return f"{self.dist}:{self.name}"

    @property
    def builtin(self) -> bool:
        return self.dist == BUILTIN_DIST and is_builtin(self.analyzer)


@dataclass
class Registry:
    """The discovered analyzers, the ones that failed to import, and name resolution."""

    entries: list[Entry] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # entry-point name -> reason

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> Registry:
        """A registry of ready analyzer objects (tests, ``tbexp.testing``)."""
        out = []
        for key, an in table.items():
            dist, ver = distribution_of(an)
            if ":" in key:
                dist = key.split(":", 1)[0]
            out.append(Entry(an.name, an, _module_of(an), dist, ver))
        return cls(entries=out)

    def primaries(self, disable: Iterable[str] = ()) -> dict[str, Entry]:
        """Bare name -> the entry it refers to (after disabling)."""
        off = set(disable)
        by_name: dict[str, list[Entry]] = {}
        for e in self.entries:
            if e.name in off or e.qualified in off:
                continue
            by_name.setdefault(e.name, []).append(e)
        return {n: sorted(es, key=lambda e: (not e.builtin, e.dist, e.value))[0] for n, es in by_name.items()}

    def duplicates(self) -> dict[str, list[Entry]]:
        by_name: dict[str, list[Entry]] = {}
        for e in self.entries:
            by_name.setdefault(e.name, []).append(e)
        return {n: es for n, es in by_name.items() if len(es) > 1}

    def table(self, disable: Iterable[str] = ()) -> dict[str, Any]:
        return {n: e.analyzer for n, e in self.primaries(disable).items()}

    def resolve(self, key: str, disable: Iterable[str] = (), required_by: str | None = None) -> tuple[str, Entry]:
        """``(plan key, entry)`` of a bare or qualified name, or a :class:`ConfigError` saying why not."""
        off = set(disable)
        via = f" (required by {required_by!r})" if required_by else ""
        prim = self.primaries(off)
        if ":" in key:
            e = next((e for e in self.entries if e.qualified == key), None)
            if e is not None:
                if key in off or e.name in off:
                    raise ConfigError(f"analyzer {key!r}{via} is disabled (analyzers.disable)")
                return (e.name if prim.get(e.name) is e else key), e
        elif key in prim:
            return key, prim[key]
        elif any(e.name == key for e in self.entries):
            raise ConfigError(f"analyzer {key!r}{via} is disabled (analyzers.disable)")
        name = key.split(":")[-1]
        if name in self.failed:
            raise ConfigError(f"analyzer {key!r}{via} failed to import: {self.failed[name]}")
        known = sorted(prim) + sorted(e.qualified for e in self.entries)
        raise ConfigError(f"unknown analyzer {key!r}{via}; installed: {sorted(set(known))}")


def discover(eps=None, *, warn: bool = True) -> Registry:
    """Load every analyzer of the entry-point group (or of ``eps``) into a :class:`Registry`."""
    if eps is None:
        eps = entry_points(group=GROUP)
    reg = Registry()
    seen: set[tuple[str, str, str]] = set()
    for ep in eps:
        dist_obj = getattr(ep, "dist", None)
        dist = getattr(dist_obj, "name", None) or ""
        if (dist, ep.name, ep.value) in seen:  # the same distribution seen twice on sys.path
            continue
        seen.add((dist, ep.name, ep.value))
        origin = f"analyzer plugin {ep.name!r} ({ep.value}, from {dist or 'an unknown distribution'})"
        try:
            an = check_analyzer(ep.load(), origin)
        except Exception as exc:  # a broken plugin must not stop the others
            reason = f"{type(exc).__name__}: {exc}"
            reg.failed[ep.name] = reason
            if warn:
                warnings.warn(f"tbexp: skipping {origin}: {reason}", RuntimeWarning, stacklevel=2)
            continue
        if dist:
            ver = getattr(dist_obj, "version", None) or _dist_version(dist)
        else:
            dist, ver = distribution_of(an)
        reg.entries.append(Entry(an.name, an, ep.value, dist, str(ver)))
    if warn:
        prim = reg.primaries()
        for name, es in reg.duplicates().items():
            used = prim[name]
            others = [e.qualified for e in es if e is not used]
            warnings.warn(
                f"tbexp: {len(es)} analyzers are named {name!r}: "
                f"{', '.join(f'{e.qualified} ({e.value})' for e in es)}; {name!r} is {used.qualified}, "
                f"use {' / '.join(repr(o) for o in others)} for the other(s), or analyzers.disable=[...]",
                RuntimeWarning, stacklevel=2,
            )
    return reg


def load_analyzers(eps=None) -> dict[str, Any]:
    """Load every analyzer of the entry-point group (or of ``eps``): bare name -> analyzer."""
    return discover(eps).table()


@lru_cache(maxsize=1)
def _cached() -> Registry:
    return discover()


def registry(refresh: bool = False) -> Registry:
    """The installed analyzers (discovered once per process; ``refresh=True`` rescans)."""
    if refresh:
        _cached.cache_clear()
    return _cached()


def available_analyzers(refresh: bool = False) -> dict[str, Any]:
    """The installed analyzers by bare name (cached; ``refresh=True`` rescans the entry points)."""
    return registry(refresh).table()


def get_analyzer(name: str) -> Any:
    """The installed analyzer of a bare or qualified name."""
    return registry().resolve(name)[1].analyzer
