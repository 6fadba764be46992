"""Analyzer plugins in-process: discovery, duplicates and disabling, isolation, declared metrics,
result checks and error texts (issue 15: P3, P4, P10 at the pipeline level)."""

from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest
from fixtures.plugin_packages import on_path, write_dist_info

import tbexp
from tbexp.analyzers import AnalysisPlan, Registry, available_analyzers, load_analyzers
from tbexp.analyzers.registry import discover
from tbexp.errors import ConfigError

BUILTINS = {"envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts"}
FIXTURES = Path(__file__).parent / "fixtures" / "plugin_analyzers.py"


def ep(name, value):
    return EntryPoint(name=name, value=value, group="tbexp.analyzers")


def _table(*names):
    t = dict(available_analyzers())
    t.update(load_analyzers([ep(n, f"fixtures.plugin_analyzers:{n}") for n in names]))
    return t


@pytest.fixture(scope="module")
def rec():
    return tbexp.simulate("case2", 8.6, duration=30)


def test_builtin_analyzers_register_through_the_entry_point_group():
    from importlib.metadata import entry_points

    names = {e.name for e in entry_points(group="tbexp.analyzers")}
    assert BUILTINS <= names
    assert BUILTINS <= set(available_analyzers())


def test_a_plugin_entry_point_is_loaded():
    table = load_analyzers([ep("peak_velocity", "fixtures.plugin_analyzers:peak_velocity")])
    assert set(table) == {"peak_velocity"}


def test_a_broken_plugin_warns_with_its_name_and_the_others_load():
    eps = [
        ep("broken", "fixtures.broken_plugin:thing"),
        ep("notone", "fixtures.plugin_analyzers:NotAnAnalyzer"),
        ep("peak_velocity", "fixtures.plugin_analyzers:peak_velocity"),
    ]
    with pytest.warns(RuntimeWarning) as rec:
        table = load_analyzers(eps)
    msgs = " | ".join(str(w.message) for w in rec)
    assert "'broken'" in msgs and "nonexistent_lib" in msgs
    assert "'notone'" in msgs
    assert set(table) == {"peak_velocity"}


def test_requesting_a_plugin_that_failed_to_import_says_why():
    with pytest.warns(RuntimeWarning):
        reg = discover([ep("broken", "fixtures.broken_plugin:thing")])
    with pytest.raises(ConfigError, match=r"'broken' failed to import: ImportError: .*nonexistent_lib"):
        AnalysisPlan.build(["broken"], table=reg)


def test_two_distributions_with_the_same_analyzer_name_warn_and_both_run_by_qualified_name(tmp_path, rec):
    # P3: a clash does not stop discovery; the bare name is the built-in, the plugin its dist:name
    write_dist_info(tmp_path, "tbexp-dup-a", "1.0", {"peak_velocity": "fixtures.plugin_analyzers:peak_velocity"})
    write_dist_info(tmp_path, "tbexp-dup-b", "2.0", {"peak_velocity": "fixtures.plugin_analyzers:peak_velocity",
                                                     "bandwidth": "fixtures.plugin_analyzers:bandwidth_clone"})
    with pytest.warns(RuntimeWarning) as w, on_path(tmp_path):
        from tbexp.analyzers import registry

        reg = registry()
        plan = AnalysisPlan.build(["tb_product", "tbexp-dup-b:bandwidth", "peak_velocity", "tbexp-dup-b:peak_velocity"])
        res = plan.run(rec)
    msgs = " | ".join(str(x.message) for x in w)
    assert "'bandwidth'" in msgs and "tbexp-dup-b:bandwidth" in msgs and "'peak_velocity'" in msgs
    assert reg.table()["bandwidth"] is available_analyzers()["bandwidth"]  # the built-in keeps its name
    assert res.ok, res.errors
    assert res.metrics["bandwidth"] == pytest.approx(tbexp.analyze(rec)["bandwidth"])
    assert res.metrics["tbexp-dup-b.bandwidth.bandwidth"] == 42.0
    assert res.metrics["peak_velocity.peak_velocity"] == res.metrics["tbexp-dup-b.peak_velocity.peak_velocity"]


def test_a_disabled_analyzer_cannot_run_and_its_duplicate_takes_the_name():
    reg = Registry.from_table(_table("peak_velocity"))
    with pytest.raises(ConfigError, match=r"'peak_velocity'.*disabled"):
        AnalysisPlan.build(["peak_velocity"], table=reg, disable=["peak_velocity"])
    with pytest.raises(ConfigError, match=r"'envelope' \(required by 'bandwidth'\) is disabled"):
        AnalysisPlan.build(["bandwidth"], table=reg, disable=["envelope"])
    assert "peak_velocity" not in AnalysisPlan.build(None, table=reg, disable=["peak_velocity"]).names


def test_analyzers_run_in_dependency_order_and_dependencies_are_added():
    plan = AnalysisPlan.build(["tb_product"], table=_table())
    names = plan.names
    assert set(names) == {"envelope", "bandwidth", "storage_time", "tb_product"}
    assert names.index("envelope") < names.index("bandwidth") < names.index("tb_product")


def test_plugin_parameters_are_validated(rec):
    with pytest.raises(ValueError, match=r"peak_velocity.*scael"):
        AnalysisPlan.build(["peak_velocity"], {"peak_velocity": {"scael": 2}}, table=_table("peak_velocity"))
    plan = AnalysisPlan.build(["peak_velocity"], {"peak_velocity": {"scale": 2}}, table=_table("peak_velocity"))
    assert plan.run(rec).metrics["peak_velocity.peak_velocity"] == pytest.approx(2 * abs(rec.omega).max())


def test_default_parameters_of_analyzers_that_do_not_run_are_not_an_error():
    # P2: the config carries every installed analyzer's parameters
    plan = AnalysisPlan.build(["storage_time"], {"tb_product": {"normalization": 1.75}, "wavelet": {}})
    assert plan.names == ("envelope", "storage_time")
    with pytest.raises(ConfigError, match=r"analyzers\.params\.tb_product.*\['normalization'\].*does not run"):
        AnalysisPlan.build(["storage_time"], {"tb_product": {"normalization": 2.0}})


def test_a_raising_analyzer_is_recorded_and_its_dependents_skipped(rec):
    plan = AnalysisPlan.build(["peak_velocity", "always_fails", "needs_failing", "not_finite"],
                              table=_table("peak_velocity", "always_fails", "needs_failing", "not_finite"))
    res = plan.run(rec)
    assert "always fails" in res.errors["always_fails"]
    assert res.errors["needs_failing"].startswith("skipped")
    assert "non-finite value (nan) for metric 'bad'" in res.errors["not_finite"]
    assert "peak_velocity.peak_velocity" in res.metrics and not any("bad" in k for k in res.metrics)


def test_a_plugin_metric_named_like_a_builtin_stays_in_its_namespace(rec):
    # P4: a plugin emitting "bandwidth" must not overwrite the built-in
    res = AnalysisPlan.build(["tb_product", "fake_bandwidth"], table=_table("fake_bandwidth")).run(rec)
    assert res.ok, res.errors
    assert res.metrics["bandwidth"] == pytest.approx(tbexp.analyze(rec)["bandwidth"]) != 42.0
    assert res.metrics["fake_bandwidth.bandwidth"] == 42.0


def test_a_declared_metric_clash_is_a_config_error_naming_both_analyzers():
    with pytest.raises(ConfigError, match=r"'bandwidth' is declared by both 'bandwidth'.*'declares_bandwidth'"):
        AnalysisPlan.build(["tb_product", "declares_bandwidth"], table=_table("declares_bandwidth"))


def test_an_analyzer_writing_into_the_record_fails_naming_itself_and_the_others_are_unaffected(rec):
    # P4: arrays reach analyzers as read-only views
    before = rec.omega.copy()
    res = AnalysisPlan.build(["writes_omega", "tb_product"], table=_table("writes_omega")).run(rec)
    assert "writes_omega" in res.errors and "read-only" in res.errors["writes_omega"]
    assert "'writes_omega' tried to modify its input" in res.errors["writes_omega"]
    assert np.array_equal(rec.omega, before) and rec.omega.flags.writeable  # the caller's record is untouched
    assert res.metrics["bandwidth"] == pytest.approx(tbexp.analyze(rec)["bandwidth"])


def test_an_analyzer_writing_into_an_upstream_result_fails(rec):
    res = AnalysisPlan.build(["writes_envelope", "tb_product"], table=_table("writes_envelope")).run(rec)
    assert "read-only" in res.errors["writes_envelope"]
    assert res.metrics["bandwidth"] == pytest.approx(tbexp.analyze(rec)["bandwidth"])


@pytest.mark.parametrize("name, text", [
    ("returns_str", "returned a str ('abc') for metric 'label', expected a float"),
    ("returns_array", "returned an ndarray of shape (3,) for metric 'peaks', expected a float"),
    ("returns_dict", "returned a dict, expected an AnalyzerResult"),
    ("undeclared", "returned undeclared metric(s) ['y']; declared: ['x']"),
])
def test_a_wrong_result_is_reported_with_its_type(rec, name, text):
    # P10: strings and arrays are not "non-finite"
    res = AnalysisPlan.build([name], table=_table(name)).run(rec)
    assert text in res.errors[name]


def test_a_failure_names_the_full_path_of_its_location(rec):
    res = AnalysisPlan.build(["always_fails"], table=_table("always_fails")).run(rec)
    assert f"{FIXTURES}:" in res.errors["always_fails"]
    assert "Traceback (most recent call last)" in res.tracebacks["always_fails"]
    assert "this analyzer always fails" in res.tracebacks["always_fails"]


def test_a_failure_in_code_compiled_from_a_string_names_its_module(rec):
    res = AnalysisPlan.build(["located"], table=_table("located")).run(rec)
    assert "ZeroDivisionError" in res.errors["located"]
    assert "<string>:4 in located (module generated.plugin_module)" in res.errors["located"]


def test_analyze_returns_the_paper_metrics_under_their_flat_names():
    m = tbexp.analyze(tbexp.simulate("case2", 8.6, duration=60))
    for k in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy"):
        assert k in m
    assert m["tb_product_normalized"] == pytest.approx(m["tb_product"] / 1.75)
    assert m["tb_product"] == pytest.approx(m["bandwidth"] * m["storage_time"])
    assert not any("." in k for k in m)
    res = AnalysisPlan.build().run(tbexp.simulate("case2", 8.6, duration=60))
    assert res.qualified()["bandwidth.bandwidth"] == res.metrics["bandwidth"]  # the namespaced name


def test_plan_tags_and_params_carry_versions_and_resolved_parameters():
    plan = AnalysisPlan.build(["tb_product", "peak_velocity"], {"peak_velocity": {"scale": 3}},
                              table=_table("peak_velocity"))
    tags, params = plan.tags(), plan.params_flat()
    assert tags["tbexp.analyzer.tb_product"].startswith("1 (tbexp ")
    assert params["analyzer.peak_velocity.scale"] == "3.0"
    assert params["analyzer.envelope.min_separation"] == "0.75"


def test_builtin_analyzers_do_not_import_the_figure_code():
    import ast

    root = Path(tbexp.__file__).parent / "analyzers"
    for f in root.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                mod = "." * node.level + (node.module or "")
                assert "figures" not in mod, f"{f.name} imports {mod}"


def test_the_plugin_guide_examples_run_as_written(monkeypatch):
    import re
    import sys
    import types

    text = (Path(__file__).resolve().parents[1] / "docs" / "plugins.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    module = types.ModuleType("tbexp_peak_ratio")
    exec(compile(blocks[0], "docs/plugins.md", "exec"), module.__dict__)
    monkeypatch.setitem(sys.modules, "tbexp_peak_ratio", module)
    ns: dict = {}
    exec(compile(blocks[-1], "docs/plugins.md", "exec"), ns)
    tests = [v for k, v in ns.items() if k.startswith("test_")]
    assert len(tests) == 1
    tests[0]()
