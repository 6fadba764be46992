"""``tbexp analyzers`` (what is installed, from where, with which parameters and metrics) and
``tbexp new-analyzer NAME`` (a ready-to-install plugin package)."""

from __future__ import annotations

import argparse
import dataclasses
import re
from pathlib import Path

from .base import declared_metrics
from .registry import registry

__all__ = ["main", "describe", "new_analyzer", "write_template"]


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
        desc = getattr(e.analyzer, "description", "") or (type(e.analyzer).__doc__ or "").strip().split("\n")[0]
        if desc:
            lines.append(f"    {desc}")
        cls = getattr(e.analyzer, "params", None)
        fields = dataclasses.fields(cls) if cls is not None and dataclasses.is_dataclass(cls) else ()
        if fields:
            lines.append("    parameters (analyzers.params.%s.<name>=…):" % e.name)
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


_PYPROJECT = '''[build-system]
requires = ["setuptools>=68", "wheel"]
build-backend = "setuptools.build_meta"

[project]
name = "tbexp-{dash}"
version = "0.1.0"
description = "tbexp analyzer plugin: {name}"
requires-python = ">=3.11"
dependencies = ["tbexp", "numpy>=1.26"]

[project.entry-points."tbexp.analyzers"]
{name} = "tbexp_{name}:{name}"

[tool.setuptools.packages.find]
where = ["src"]
'''

_MODULE = '''"""The {name} analyzer (a tbexp plugin). Edit the params, the metrics and the body."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbexp.analyzers import AnalyzerError, AnalyzerResult, Metric, analyzer

__all__ = ["{name}", "{cls}Params"]


@dataclass(frozen=True)
class {cls}Params:
    min_peaks: int = 3  # analyzers.params.{name}.min_peaks=…

    def __post_init__(self):
        if self.min_peaks < 2:
            raise ValueError(f"min_peaks must be at least 2, got {{self.min_peaks}}")


@analyzer(name="{name}", requires=("envelope",), params={cls}Params, version="1",
          metrics=[Metric("first_peak", "rad/s", "largest maximum of |θ'|")])
def {name}(record, upstream, params):
    """The first (largest) envelope maximum of |θ'|."""
    env = upstream["envelope"].arrays["envelope"]  # tbexp.signal.Envelope (read-only)
    if len(env.peak_values) < params.min_peaks:
        raise AnalyzerError(f"need at least {{params.min_peaks}} maxima, got {{len(env.peak_values)}}")
    return AnalyzerResult(metrics={{"first_peak": float(np.max(env.peak_values))}})
'''

_TEST = '''"""Tests of the {name} analyzer, run without installing it (tbexp.testing)."""

import numpy as np

from tbexp import testing
from tbexp_{name} import {name}


def test_{name}_is_the_largest_velocity_maximum_of_a_decaying_sine():
    rec = testing.make_record(amplitude=2.0, decay=0.05, omega0=3.0, duration=60.0)
    res = testing.run_analyzer({name}, rec)
    testing.check_metrics({name}, res)
    # |θ'| of A e^(-σt) sin(ω0 t) peaks near t = π/(2 ω0) at about A ω0 e^(-σ π/(2 ω0))
    expected = 2.0 * 3.0 * np.exp(-0.05 * np.pi / 6.0)
    assert abs(res.metrics["first_peak"] - expected) < 0.01 * expected
'''

_README = '''# tbexp-{dash}

A tbexp analyzer plugin (made by `tbexp new-analyzer {name}`).

```bash
pip install -e .                     # into the environment that has tbexp
tbexp analyzers                      # {name} is listed with its parameters and metrics
tbexp case=case1 'analyzers.run=[{name}]' analyzers.params.{name}.min_peaks=4
pytest tests                         # the analyzer's tests (tbexp.testing)
```

Its metric appears in MLflow as `{name}.first_peak_mean`, `_std`, `_n`. See docs/plugins.md of tbexp.
'''


def write_template(name: str, where: str | Path = ".") -> Path:
    """Write a plugin package ``tbexp-<name>/`` with one analyzer, its test and a README; its path."""
    if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        raise ValueError(f"analyzer name {name!r}: use lower-case letters, digits and '_' (a Python identifier)")
    dash = name.replace("_", "-")
    root = Path(where) / f"tbexp-{dash}"
    if root.exists():
        raise FileExistsError(f"{root} exists; choose another name or folder")
    cls = "".join(p.capitalize() for p in name.split("_"))
    fmt = {"name": name, "dash": dash, "cls": cls}
    files = {
        "pyproject.toml": _PYPROJECT,
        f"src/tbexp_{name}/__init__.py": _MODULE,
        f"tests/test_{name}.py": _TEST,
        "README.md": _README,
    }
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text.format(**fmt))
    return root


def new_analyzer(argv: list[str] | None = None) -> int:
    """``tbexp new-analyzer NAME [--dir DIR]``: a new plugin package from a template."""
    p = argparse.ArgumentParser(prog="tbexp new-analyzer", description="create a tbexp analyzer plugin package")
    p.add_argument("name", help="analyzer name (a Python identifier, e.g. peak_ratio)")
    p.add_argument("--dir", default=".", help="folder to create tbexp-<name>/ in (default: here)")
    a = p.parse_args(argv)
    try:
        root = write_template(a.name, a.dir)
    except (ValueError, FileExistsError) as exc:
        print(f"tbexp new-analyzer: {exc}")
        return 2
    print(f"created {root}: pip install -e {root}; then tbexp analyzers")
    return 0
