"""``tbexp analyzers``: what is installed, from where, with which parameters and metrics.

``tbexp new-analyzer NAME`` (a ready-to-install plugin package) is :mod:`tbexp.cli.commands.new_analyzer`.
"""

from __future__ import annotations

import argparse
import dataclasses

from ...analyzers.base import declared_metrics
from ...analyzers.registry import registry

__all__ = ["main", "describe"]


def describe(disable: list[str] | tuple[str, ...] = ()) -> str:
    """The text of ``tbexp analyzers``: every analyzer with its origin, parameters and metrics."""
    reg = registry()
    prim = reg.primaries(disable)
    lines = []
    for e in sorted(reg.entries, key=lambda e: (e.name, e.qualified)):
        primary = prim.get(e.name) is e
        label = e.name if primary else e.qualified
        state = "" if primary else "  [disabled]" if e.name in disable or e.qualified in disable else \
            f"  [duplicate name: use {e.qualified!r}]"
        lines.append(f"{label}  ({e.dist} {e.dist_version}){state}")
        lines.append(f"    entry point: {e.value}")
        lines.append(f"    version: {e.analyzer.version}   requires: {list(e.analyzer.requires) or '-'}")
        own_class = not type(e.analyzer).__module__.startswith("tbexp.")  # not tbexp's wrapper of a function
        desc = getattr(e.analyzer, "description", "") or (
            (type(e.analyzer).__doc__ or "").strip().split("\n")[0] if own_class else "")
        if desc:
            lines.append(f"    {desc}")
        cls = getattr(e.analyzer, "params", None)
        fields = dataclasses.fields(cls) if cls is not None and dataclasses.is_dataclass(cls) else ()
        if fields:
            lines.append(f"    parameters (analyzers.params.{e.name}.<name>=…):")
            for f in fields:
                d = f.default if f.default is not dataclasses.MISSING else (
                    "<factory>" if f.default_factory is not dataclasses.MISSING else "<required>")
                tp = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
                lines.append(f"      {f.name} = {d!r}  ({tp})")
        else:
            lines.append("    parameters: none")
        ms = declared_metrics(e.analyzer)
        if ms:
            lines.append("    metrics:")
            for m in ms:
                shown = m.name if e.builtin else f"{label.replace(':', '.')}.{m.name}"
                lines.append(f"      {shown}  [{m.unit or '?'}]  {m.description}")
        else:
            lines.append("    metrics: not declared")
    for name, reason in sorted(reg.failed.items()):
        lines.append(f"{name}  FAILED TO IMPORT: {reason}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``tbexp analyzers [--disable NAME …]``."""
    p = argparse.ArgumentParser(prog="tbexp analyzers", description="list the installed analyzers")
    p.add_argument("--disable", nargs="*", default=[], help="names to show as disabled")
    a = p.parse_args(argv)
    print(describe(a.disable))
    return 0
