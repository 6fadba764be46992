"""The one entry-point registry mechanism (:mod:`tbexp.plugins`) that sources and analyzers share."""

from __future__ import annotations

import pytest

from tbexp.plugins import Plugin, PluginRegistry, discover


class _Dist:
    def __init__(self, name):
        self.name, self.version = name, "1.0"


class _EP:
    def __init__(self, name, value, dist, obj):
        self.name, self.value, self.dist, self._obj = name, value, _Dist(dist), obj

    def load(self):
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


def _check(obj, name, origin):
    if obj == "bad":
        raise TypeError(f"{origin}: not a thing")
    return obj


def test_the_same_distribution_twice_is_one_plugin_and_a_clash_goes_to_the_first_distribution_alphabetically():
    eps = [_EP("x", "b:x", "dist-b", 2), _EP("x", "a:x", "dist-a", 1), _EP("x", "a:x", "dist-a", 1)]
    with pytest.warns(RuntimeWarning, match=r"2 things are named 'x': dist-b:x \(b:x\), dist-a:x \(a:x\); "
                                            r"'x' is dist-a:x, use 'dist-b:x' for the other\(s\)!$"):
        reg = discover("g", "thing", _check, eps, clash_hint="!")
    assert len(reg.plugins) == 2
    assert reg.find("x").obj == 1 and reg.find("dist-b:x").obj == 2 and reg.find("dist-c:x") is None
    assert reg.primaries(disable=["dist-a:x"])["x"].obj == 2


def test_a_plugin_that_fails_or_is_refused_is_skipped_with_one_warning_and_remembered():
    eps = [_EP("gone", "nowhere:x", "d", ImportError("No module named 'nowhere'")), _EP("odd", "m:odd", "d", "bad"),
           _EP("ok", "m:ok", "d", 3)]
    with pytest.warns(RuntimeWarning) as w:
        reg = discover("g", "thing", _check, eps)
    assert [str(x.message) for x in w] == [
        "tbexp: skipping thing plugin 'gone' (nowhere:x, from d): ImportError: No module named 'nowhere'",
        "tbexp: skipping thing plugin 'odd' (m:odd, from d): TypeError: thing plugin 'odd' (m:odd, from d): not a thing"]
    assert set(reg.failed) == {"gone", "odd"} and [p.name for p in reg.plugins] == ["ok"]


def test_a_builtin_keeps_its_name_whatever_the_distributions_are_called():
    class Mine:
        pass

    Mine.__module__ = "tbexp.sources.simulated"
    reg = PluginRegistry([Plugin("x", 1, "a:x", "aaa"), Plugin("x", Mine, "tbexp.sources.simulated:Mine", "tbexp")])
    assert reg.primaries()["x"].obj is Mine and reg.primaries()["x"].qualified == "tbexp:x"
