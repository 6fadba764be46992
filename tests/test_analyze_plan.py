"""``tbexp.analyze`` without arguments reuses one default plan per analyzer registry."""

from __future__ import annotations

import tbexp
from tbexp.analyzers.pipeline import AnalysisPlan, _default_plan
from tbexp.analyzers.registry import registry


def test_default_plan_is_built_once_per_registry():
    assert _default_plan() is _default_plan()
    assert _default_plan().registry is registry()


def test_default_plan_is_rebuilt_when_the_registry_is_rescanned():
    before = _default_plan()
    fresh = registry(refresh=True)
    after = _default_plan()
    assert after is not before and after.registry is fresh
    assert after.names == before.names


def test_analyze_with_the_cached_plan_gives_the_built_plans_metrics():
    rec = tbexp.simulate("case2", 11.2, duration=30.0)
    assert tbexp.analyze(rec) == AnalysisPlan.build().run(rec, raise_errors=True).metrics


def test_analyze_with_params_does_not_use_the_default_plan():
    rec = tbexp.simulate("case1", 15.0, duration=30.0)
    held = tbexp.analyze(rec, params={"envelope": {"left": "hold"}})
    assert held["bandwidth"] != tbexp.analyze(rec)["bandwidth"]
