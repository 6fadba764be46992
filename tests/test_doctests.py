"""The Examples sections of tbexp.signal and tbexp.model run as doctests."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import tbexp.model
import tbexp.signal


def _modules():
    for pkg in (tbexp.signal, tbexp.model):
        yield pkg.__name__
        for info in pkgutil.iter_modules(pkg.__path__):
            yield f"{pkg.__name__}.{info.name}"


@pytest.mark.parametrize("name", sorted(_modules()))
def test_examples_in_docstrings_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} doctest examples failed in {name}"


def test_public_functions_have_examples():
    import inspect

    missing = []
    for pkg in (tbexp.signal,):
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            if inspect.isfunction(obj) and "Examples\n" not in (obj.__doc__ or ""):
                missing.append(name)
    assert missing == []
