"""numpydoc on the public API: every parameter documented with a type, returns documented,
and an Examples section on every public ``tbexp.signal`` and ``tbexp.model`` function.

The public API is what ``tbexp.__all__``, ``tbexp.signal.__all__``, ``tbexp.model.__all__``
and ``tbexp.identify.__all__`` export (functions and classes; for a dataclass its init
fields, under ``Parameters`` or ``Attributes``). The sections are read the way numpydoc
reads them: a title underlined with dashes, entries ``name : type`` (several names may share
one entry, ``a, b : float``) at the section's indentation, descriptions indented below.
The Examples run as doctests in tests/test_doctests.py.
"""

from __future__ import annotations

import dataclasses
import inspect
import re

import pytest

import tbexp
import tbexp.identify
import tbexp.model
import tbexp.signal

PACKAGES = (tbexp, tbexp.signal, tbexp.model, tbexp.identify)
WITH_EXAMPLES = (tbexp.signal, tbexp.model)


def sections(doc: str | None) -> dict[str, list[str]]:
    """Section title -> its lines (numpydoc layout: the title, then a line of dashes)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    out: dict[str, list[str]] = {}
    current = None
    for i, line in enumerate(lines):
        if re.fullmatch(r"-{3,}", line.strip()):
            continue
        if line.strip() and i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()):
            current = line.strip()
            out[current] = []
        elif current is not None:
            out[current].append(line)
    return out


def entries(block: list[str]) -> list[str]:
    """The entry lines of a Parameters/Attributes/Returns block (not indented)."""
    return [line for line in block if line.strip() and not line.startswith(" ")]


def public_parameters(obj) -> list[str]:
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj):
        return [f.name for f in dataclasses.fields(obj) if f.init]
    sig = inspect.signature(obj)
    return [p.name for p in sig.parameters.values() if p.name != "self"]


def problems(obj, need_examples: bool) -> list[str]:
    """What the docstring of ``obj`` lacks (empty: nothing)."""
    found = []
    sec = sections(obj.__doc__)
    block = sec.get("Parameters", []) + (sec.get("Attributes", []) if inspect.isclass(obj) else [])
    documented = set()
    for entry in entries(block):
        names, sep, typ = entry.partition(" : ")
        if not sep or not typ.strip():
            found.append(f"entry without a type: {entry.strip()!r}")
        documented |= {n.strip().lstrip("*") for n in names.split(",")}
    missing = [p for p in public_parameters(obj) if p not in documented]
    if missing:
        found.append(f"parameters not documented: {missing}")
    if inspect.isfunction(obj):
        returns = entries(sec.get("Returns", []) + sec.get("Yields", []))
        if inspect.signature(obj).return_annotation not in (None, "None") and not returns:
            found.append("no Returns section (with the returned type)")
        if need_examples and ">>>" not in "\n".join(sec.get("Examples", [])):
            found.append("no Examples section with a doctest")
    return found


def public_objects():
    for pkg in PACKAGES:
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            if inspect.ismodule(obj):  # `import tbexp.identify` shadows the lazy tbexp.identify function
                obj = pkg.__getattr__(name)
            if inspect.isfunction(obj) or inspect.isclass(obj):
                yield pytest.param(obj, pkg in WITH_EXAMPLES, id=f"{pkg.__name__}.{name}")


@pytest.mark.parametrize(("obj", "need_examples"), list(public_objects()))
def test_public_object_has_numpydoc_with_types(obj, need_examples):
    assert problems(obj, need_examples) == []


def test_the_api_covered_includes_the_entry_points():
    ids = {p.id for p in public_objects()}
    assert {"tbexp.simulate", "tbexp.analyze", "tbexp.identify", "tbexp.track_video",
            "tbexp.signal.envelope", "tbexp.model.solve_exact", "tbexp.identify.fit_restitution"} <= ids
    assert len(ids) > 60


def _documented(x: float, y: float = 1.0) -> float:
    """Sum.

    Parameters
    ----------
    x, y : float
        Terms.

    Returns
    -------
    float

    Examples
    --------
    >>> _documented(1.0)
    2.0
    """
    return x + y


def _untyped(x, y=1.0):
    """Sum.

    Parameters
    ----------
    x:
        A term.
    """
    return x + y


def test_the_check_passes_a_complete_docstring():
    assert problems(_documented, need_examples=True) == []


def test_the_check_flags_untyped_and_missing_parameters_returns_and_examples():
    found = problems(_untyped, need_examples=True)
    assert "entry without a type: 'x:'" in found
    assert "parameters not documented: ['x', 'y']" in found  # 'x:' is not numpydoc's 'x : type'
    assert "no Returns section (with the returned type)" in found
    assert "no Examples section with a doctest" in found
