"""The import graph, read from the AST: one-way layers, commands only at the edge, no circle.

The layers (docs/architecture.md draws the same table): a study flows
conf → sources → record → analyzers → aggregate → tracking, and the imports run the other
way, down to ``tbexp.signal`` (pure functions on arrays), ``tbexp.record`` (the data every
source returns) and ``tbexp.model`` (the pendulum and its solvers) at the bottom.
:data:`MAY_IMPORT` lists, for every package, what it may import; ``tbexp.cli`` (every
command) is the edge: it may import anything and nothing imports it. Every import statement
counts, also those inside functions (a lazy import is still an arrow). ``tbexp.errors`` is a
leaf every layer may use.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "tbexp"

#: what each package may import (besides itself): the one-way graph of docs/architecture.md
MAY_IMPORT: dict[str, tuple[str, ...]] = {
    "tbexp.errors": (),
    "tbexp.progress": (),
    "tbexp.plugins": (),  # the entry-point registry mechanism of sources and analyzers
    "tbexp.signal": ("tbexp.errors",),
    "tbexp.record": ("tbexp.errors",),
    "tbexp.model": ("tbexp.signal", "tbexp.record", "tbexp.errors"),
    "tbexp.figures": ("tbexp.signal", "tbexp.errors"),
    "tbexp.tracking": ("tbexp.errors",),
    "tbexp.sources": ("tbexp.model", "tbexp.signal", "tbexp.record", "tbexp.plugins", "tbexp.errors"),
    "tbexp.analyzers": ("tbexp.signal", "tbexp.record", "tbexp.plugins", "tbexp.errors"),
    "tbexp.identify": ("tbexp.model", "tbexp.signal", "tbexp.record", "tbexp.errors"),
    "tbexp.testing": ("tbexp.analyzers", "tbexp.model", "tbexp.signal", "tbexp.record", "tbexp.errors"),
    "tbexp.experiment": ("tbexp.sources", "tbexp.analyzers", "tbexp.tracking", "tbexp.figures", "tbexp.model",
                         "tbexp.progress", "tbexp.signal", "tbexp.record", "tbexp.errors"),
    "tbexp.paper": ("tbexp.experiment", "tbexp.identify", "tbexp.sources", "tbexp.analyzers", "tbexp.tracking",
                    "tbexp.figures", "tbexp.model", "tbexp.progress", "tbexp.signal", "tbexp.record", "tbexp.errors"),
    "tbexp.design": ("tbexp.paper", "tbexp.experiment", "tbexp.identify", "tbexp.sources", "tbexp.analyzers",
                     "tbexp.tracking", "tbexp.figures", "tbexp.model", "tbexp.progress", "tbexp.signal",
                     "tbexp.record", "tbexp.errors"),
    # the package face (`import tbexp`: simulate, analyze, track_video, identify)
    "tbexp": ("tbexp.identify", "tbexp.sources", "tbexp.analyzers", "tbexp.model", "tbexp.signal", "tbexp.record"),
}
#: the edge: every command; it may import every package above, and nothing imports it
EDGE = "tbexp.cli"

ALLOWED = {layer: (layer, *MAY_IMPORT[layer]) for layer in ("tbexp.signal", "tbexp.record", "tbexp.model")}

#: research scripts run as ``python -m tbexp.design.X`` (argparse, ``__main__``): not ``tbexp`` subcommands yet
KNOWN_SCRIPTS = {"tbexp/design/case3_table.py", "tbexp/design/measurement_bias.py", "tbexp/design/sensitivity.py"}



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
    imports = {m: line for line, m in _imports(PKG / "model" / "simulate.py")}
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


def test_identify_does_not_import_experiment():
    bad = []
    for path in _files("tbexp.identify"):
        bad += [f"{path.relative_to(PKG.parent)}:{line} imports {mod}"
                for line, mod in _imports(path) if mod == "tbexp.experiment" or mod.startswith("tbexp.experiment.")]
    assert not bad, "\n".join(bad)


def _package(module: str) -> str:
    """The layer a module belongs to: ``tbexp`` (the face) or ``tbexp.X``."""
    return ".".join(module.split(".")[:2])


def _all_files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.py") if "conf" not in p.relative_to(root).parts[:1])


def _layer_violations(root: Path) -> list[str]:
    bad = []
    for path in _all_files(root):
        src = _package(_module_name(path))
        for line, mod in _imports(path):
            dst = _package(mod)
            where = f"{path.relative_to(root.parent)}:{line} imports {mod}"
            if dst == src or src == EDGE:
                continue
            if src not in MAY_IMPORT:
                bad.append(f"{where}: {src} is not in the layers (MAY_IMPORT, docs/architecture.md)")
            elif dst not in MAY_IMPORT[src]:
                bad.append(f"{where}: {src} may import only {', '.join(MAY_IMPORT[src]) or 'nothing of tbexp'}")
    return bad


def test_the_layers_are_one_way():
    order: list[str] = []  # a topological order exists iff the table has no circle
    todo = dict(MAY_IMPORT)
    while todo:
        ready = [p for p, deps in todo.items() if all(d in order for d in deps)]
        assert ready, f"the layers have a circle among {sorted(todo)}"
        order += sorted(ready)
        for p in ready:
            del todo[p]
    assert EDGE not in {d for deps in MAY_IMPORT.values() for d in deps}


def test_every_package_imports_only_the_layers_below_it():
    bad = _layer_violations(PKG)
    assert not bad, "\n".join(bad)


def test_an_import_of_the_edge_from_a_layer_is_found(tmp_path, monkeypatch):
    monkeypatch.setattr(__import__(__name__), "PKG", tmp_path / "tbexp")
    fake = tmp_path / "tbexp" / "paper"
    fake.mkdir(parents=True)
    (fake / "bad.py").write_text("def f():\n    from ..cli.commands import paper\n")
    assert _layer_violations(tmp_path / "tbexp") == [
        "tbexp/paper/bad.py:2 imports tbexp.cli.commands: tbexp.paper may import only " + ", ".join(MAY_IMPORT["tbexp.paper"])]


def _is_command(path: Path) -> bool:
    """A module that is a command: a top-level ``main``, argparse, or ``if __name__ == "__main__"``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name == "main":
            return True
        if (isinstance(node, ast.If) and isinstance(node.test, ast.Compare)
                and isinstance(node.test.left, ast.Name) and node.test.left.id == "__name__"):
            return True
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name == "argparse" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and node.module == "argparse":
            return True
    return False


def _commands_outside_the_edge(root: Path) -> set[str]:
    edge = root / "cli"
    return {str(p.relative_to(root.parent)) for p in _all_files(root)
            if edge not in p.parents and _is_command(p)}


def test_every_command_lives_in_cli():
    found = _commands_outside_the_edge(PKG)
    assert not found - KNOWN_SCRIPTS, f"commands outside tbexp/cli/: {sorted(found - KNOWN_SCRIPTS)}"
    assert not KNOWN_SCRIPTS - found, f"no longer scripts: delete from KNOWN_SCRIPTS: {sorted(KNOWN_SCRIPTS - found)}"


def test_a_command_outside_cli_is_found(tmp_path, monkeypatch):
    monkeypatch.setattr(__import__(__name__), "PKG", tmp_path / "tbexp")
    fake = tmp_path / "tbexp" / "identify"
    fake.mkdir(parents=True)
    (fake / "fit.py").write_text("def fit():\n    return 1\n")
    (fake / "tool.py").write_text("import argparse\n")
    (fake / "run.py").write_text("import sys\n\nif __name__ == '__main__':\n    sys.exit(0)\n")
    (tmp_path / "tbexp" / "cli").mkdir()
    (tmp_path / "tbexp" / "cli" / "identify.py").write_text("import argparse\n\ndef main(argv):\n    return 0\n")
    assert _commands_outside_the_edge(tmp_path / "tbexp") == {"tbexp/identify/tool.py", "tbexp/identify/run.py"}


def _import_graph(root: Path) -> dict[str, set[str]]:
    """module -> the tbexp modules it imports (``from P import x``: P.x if that is a module, else P).

    Importing ``a.b.c`` also runs ``a.b``'s ``__init__`` first; that implicit arrow to a parent
    package is not drawn (every package's face imports its own modules).
    """
    files = {_module_name(p): p for p in _all_files(root)}

    def resolve(target: str) -> str | None:
        while target not in files:
            if "." not in target:
                return None
            target = target.rsplit(".", 1)[0]
        return target

    graph: dict[str, set[str]] = {m: set() for m in files}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        targets = []
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets += [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    mod = ".".join(base[: len(base) - (node.level - 1)] + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets += [f"{mod}.{a.name}" if f"{mod}.{a.name}" in files else mod for a in node.names]
        for target in targets:
            r = resolve(target) if target == "tbexp" or target.startswith("tbexp.") else None
            if r is not None and r != name:
                graph[name].add(r)
    return graph


def _circles(graph: dict[str, set[str]]) -> list[set[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, edges = work[-1]
            w = next(edges, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(comp)
    return out


def test_no_import_circle_anywhere_in_tbexp():
    circles = _circles(_import_graph(PKG))
    assert not circles, f"import circles: {[sorted(c) for c in circles]}"


def test_an_import_circle_is_found(tmp_path, monkeypatch):
    monkeypatch.setattr(__import__(__name__), "PKG", tmp_path / "tbexp")
    fake = tmp_path / "tbexp" / "sources"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("from .a import x\n")
    (fake / "a.py").write_text("from . import b\nx = 1\n")
    (fake / "b.py").write_text("def f():\n    from .c import y\n")
    (fake / "c.py").write_text("from tbexp.sources.a import x as y\n")
    (fake / "d.py").write_text("from . import a\n")
    graph = _import_graph(tmp_path / "tbexp")
    assert graph["tbexp.sources.a"] == {"tbexp.sources.b"}
    assert _circles(graph) == [{"tbexp.sources.a", "tbexp.sources.b", "tbexp.sources.c"}]


def test_the_architecture_page_draws_these_layers():
    import re

    page = (PKG.parent / "docs" / "architecture.md").read_text()
    table = page[page.index("| package | may import |"):].split("\n\n", 1)[0]
    drawn = {}
    for row in table.splitlines()[2:]:
        package, allowed = (cell.strip() for cell in row.strip("|").split("|"))
        drawn[package.strip("`")] = tuple(re.findall(r"`([\w.]+)`", allowed))
    assert drawn.pop(EDGE) == ()  # "everything (the edge; nothing imports it)"
    assert drawn == MAY_IMPORT


#: the longest a module of tbexp/ may be (issue 29: a longer one is split along its seams)
MAX_LINES = 450


def _long_modules(root: Path) -> list[str]:
    return [f"{p.relative_to(root.parent)}: {n} lines" for p in sorted(root.rglob("*.py"))
            if (n := len(p.read_text().splitlines())) > MAX_LINES]


def test_no_module_is_over_450_lines():
    long = _long_modules(PKG)
    assert not long, f"modules over {MAX_LINES} lines (split them along their seams): {long}"


def test_a_long_module_is_found(tmp_path):
    fake = tmp_path / "tbexp" / "signal"
    fake.mkdir(parents=True)
    (fake / "short.py").write_text("x = 1\n" * MAX_LINES)
    (fake / "long.py").write_text("x = 1\n" * (MAX_LINES + 1))
    assert _long_modules(tmp_path / "tbexp") == [f"tbexp/signal/long.py: {MAX_LINES + 1} lines"]
