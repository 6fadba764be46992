"""The import graph, read from the AST: the science layer imports nothing above it.

``tbexp.signal`` (pure functions on arrays), ``tbexp.record`` (the data every source returns)
and ``tbexp.model`` (the pendulum and its solvers) are the bottom of the graph
conf → sources → record → analyzers → aggregate → tracking. Every import statement counts,
also those inside functions (a lazy import is still an arrow). ``tbexp.errors`` is a leaf
every layer may use.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "tbexp"

ALLOWED = {
    "tbexp.signal": ("tbexp.signal", "tbexp.errors"),
    "tbexp.record": ("tbexp.record", "tbexp.errors"),
    "tbexp.model": ("tbexp.model", "tbexp.signal", "tbexp.record", "tbexp.errors"),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module) of every tbexp import in a file."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if node.module is None:  # from . import x: x may be a submodule
                out += [(node.lineno, f"{mod}.{a.name}") for a in node.names]
            else:
                out.append((node.lineno, mod))
    return [(line, m) for line, m in out if m == "tbexp" or m.startswith("tbexp.")]


def _files(layer: str) -> list[Path]:
    root = PKG.joinpath(*layer.split(".")[1:])
    return sorted(root.rglob("*.py")) if root.is_dir() else [root.with_suffix(".py")]


def _violations(layer: str, allowed: tuple[str, ...]) -> list[str]:
    bad = []
    for path in _files(layer):
        for line, mod in _imports(path):
            if not any(mod == a or mod.startswith(a + ".") for a in allowed):
                bad.append(f"{path.relative_to(PKG.parent)}:{line} imports {mod}")
    return bad


def test_relative_imports_resolve_to_absolute_names():
    imports = dict((m, line) for line, m in _imports(PKG / "model" / "simulate.py"))
    assert {"tbexp.record", "tbexp.model.cases", "tbexp.model.exact"} <= set(imports)


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_science_layer_imports_nothing_above_it(layer):
    assert _files(layer), layer
    bad = _violations(layer, ALLOWED[layer])
    assert not bad, "\n".join(bad)


def test_a_lazy_upward_import_is_found(tmp_path, monkeypatch):
    fake = tmp_path / "tbexp" / "signal"
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text("def f():\n    from ..experiment import runner\n")
    monkeypatch.setattr(__import__(__name__), "PKG", tmp_path / "tbexp")
    assert _violations("tbexp.signal", ALLOWED["tbexp.signal"]) == ["tbexp/signal/bad.py:2 imports tbexp.experiment"]


# tracking takes plain rows, tables and figures (tbexp.tracking.base): it never reads the runner's results
def test_tracking_does_not_import_experiment():
    bad = []
    for path in _files("tbexp.tracking"):
        bad += [f"{path.relative_to(PKG.parent)}:{line} imports {mod}"
                for line, mod in _imports(path) if mod == "tbexp.experiment" or mod.startswith("tbexp.experiment.")]
    assert not bad, "\n".join(bad)
