"""Analyzer discovery through the ``tbexp.analyzers`` entry-point group.

Built-in analyzers register through the same group as third-party ones (see
``pyproject.toml``), the way xarray discovers its backends. A plugin that fails to
load is reported with a warning naming it and skipped; two analyzers with the same
name are an error.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from importlib.metadata import entry_points
from typing import Any

__all__ = ["GROUP", "available_analyzers", "get_analyzer", "load_analyzers", "DuplicateAnalyzerError", "check_analyzer"]

GROUP = "tbexp.analyzers"


class DuplicateAnalyzerError(RuntimeError):
    """Two entry points provide an analyzer with the same name."""


def check_analyzer(obj: Any, origin: str) -> Any:
    """Return an analyzer object from an entry point's target, or raise TypeError."""
    if isinstance(obj, type):
        obj = obj()
    missing = [a for a in ("name", "requires", "params", "version") if not hasattr(obj, a)]
    if missing or not callable(obj):
        raise TypeError(f"{origin}: not an analyzer (missing {missing or ['__call__']})")
    if not isinstance(obj.name, str) or not obj.name:
        raise TypeError(f"{origin}: analyzer name must be a non-empty string")
    return obj


def load_analyzers(eps=None) -> dict[str, Any]:
    """Load every analyzer of the entry-point group (or of ``eps``), by name."""
    if eps is None:
        eps = entry_points(group=GROUP)
    found: dict[str, tuple[Any, str]] = {}
    seen: dict[str, str] = {}
    for ep in eps:
        if seen.get(ep.name) == ep.value:  # the same distribution seen twice on sys.path
            continue
        if ep.name in seen:
            raise DuplicateAnalyzerError(
                f"two analyzer plugins are named {ep.name!r}: {seen[ep.name]} and {ep.value}; "
                "uninstall one or rename it"
            )
        seen[ep.name] = ep.value
        dist = getattr(getattr(ep, "dist", None), "name", None) or "?"
        origin = f"analyzer plugin {ep.name!r} ({ep.value}, from {dist})"
        try:
            an = check_analyzer(ep.load(), origin)
        except Exception as exc:  # a broken plugin must not stop the others
            warnings.warn(f"tbexp: skipping {origin}: {type(exc).__name__}: {exc}", RuntimeWarning, stacklevel=2)
            continue
        if an.name in found and found[an.name][1] != ep.value:
            raise DuplicateAnalyzerError(
                f"two analyzers are named {an.name!r}: {found[an.name][1]} and {ep.value}; "
                "uninstall one or rename it"
            )
        found[an.name] = (an, ep.value)
    return {name: an for name, (an, _) in found.items()}


@lru_cache(maxsize=1)
def _cached() -> dict[str, Any]:
    return load_analyzers()


def available_analyzers(refresh: bool = False) -> dict[str, Any]:
    """The installed analyzers by name (cached; ``refresh=True`` rescans the entry points)."""
    if refresh:
        _cached.cache_clear()
    return dict(_cached())


def get_analyzer(name: str) -> Any:
    table = available_analyzers()
    try:
        return table[name]
    except KeyError:
        raise ValueError(f"unknown analyzer {name!r}; installed: {sorted(table)}") from None
