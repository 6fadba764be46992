"""``tbexp new-analyzer NAME``: a ready-to-install analyzer plugin package from a template
(pyproject with the entry point, the analyzer with declared metrics, a test, a README)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

__all__ = ["main", "write_template"]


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


def main(argv: list[str] | None = None) -> int:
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
