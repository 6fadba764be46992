"""The Examples sections of the public API run as doctests: tbexp.signal, tbexp.model,
tbexp.identify, tbexp.record and ``tbexp.analyze`` (tests/test_docstrings.py checks that
every public signal and model function has one)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import tbexp.identify
import tbexp.model
import tbexp.signal

SKIP = {"tbexp.identify.figures"}  # matplotlib: no examples


def _modules():
    yield "tbexp.record"
    yield "tbexp.analyzers.pipeline"
    for pkg in (tbexp.signal, tbexp.model, tbexp.identify):
        yield pkg.__name__
        for info in pkgutil.iter_modules(pkg.__path__):
            name = f"{pkg.__name__}.{info.name}"
            if name not in SKIP:
                yield name


@pytest.mark.parametrize("name", sorted(_modules()))
def test_examples_in_docstrings_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name}"
