"""Fingerprints of code that results depend on: tbexp's science code, plugin packages (whole
top-level package) and tbexp's figure code. Part of the cache keys of :mod:`tbexp.experiment.run`."""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path
from typing import Any

from .memo_key import package_roots

__all__ = ["code_version", "plugin_versions", "figure_code_version", "tree_hash"]

#: the tbexp package folder
PACKAGE = Path(__file__).resolve().parents[2]


@cache
def code_version() -> str:
    """Hash of the science and analyzer code (part of every cache key)."""
    h = hashlib.sha256()
    for sub in ("model", "signal", "sources", "analyzers", "record.py"):
        p = PACKAGE / sub
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            h.update(str(f.relative_to(PACKAGE)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def tree_hash(paths: set[Path]) -> str:
    """A 16-hex-digit SHA-256 of the files below ``paths`` (names and contents; no bytecode).

    Parameters
    ----------
    paths : set of pathlib.Path
        Files and folders (every file below a folder counts).
    """
    h = hashlib.sha256()
    for base in sorted(paths):
        files = sorted(f for f in base.rglob("*") if f.is_file() and "__pycache__" not in f.parts
                       and f.suffix not in (".pyc", ".pyo")) if base.is_dir() else [base]
        for f in files:
            h.update(str(f.relative_to(base.parent)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def plugin_versions(plan: Any) -> dict[str, str]:
    """Per analyzer: its version, its distribution and version and, for plugins, the content
    hash of their whole top-level package (every file: helper modules and data included).

    Parameters
    ----------
    plan : tbexp.analyzers.pipeline.AnalysisPlan
        The analyzers that run.

    Returns
    -------
    dict of str to str
        ``{analyzer name: "<version>@<dist>==<dist version>[:<package hash>]"}``.
    """
    out = {}
    for key, entry in zip(plan.names, plan.entries, strict=False):
        an = entry.analyzer
        ver = f"{an.version}@{entry.dist}=={entry.dist_version}"
        if not entry.builtin:
            mods = {entry.value.split(":")[0], getattr(getattr(an, "func", None), "__module__", None) or "",
                    type(an).__module__}
            roots = package_roots({m for m in mods if m and not m.startswith(("tbexp.", "builtins"))})
            ver += ":" + (tree_hash(roots) if roots else "nohash")
        out[key] = ver
    return out


@cache
def figure_code_version() -> str:
    """Hash of tbexp's figure code: a cached test's figures are redrawn when it changes."""
    return tree_hash({PACKAGE / "figures"})
