"""Analyzer plugins: discovery through entry points, broken and duplicate plugins, the pipeline."""

import os
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

import tbexp
from tbexp.analyzers import AnalysisPlan, available_analyzers, load_analyzers
from tbexp.analyzers.registry import DuplicateAnalyzerError

ROOT = Path(__file__).resolve().parents[1]
BUILTINS = {"envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts"}


def ep(name, value):
    return EntryPoint(name=name, value=value, group="tbexp.analyzers")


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


def test_two_plugins_with_the_same_name_are_an_error():
    eps = [ep("peak_velocity", "fixtures.plugin_analyzers:peak_velocity"),
           ep("peak_velocity", "fixtures.plugin_analyzers:always_fails")]
    with pytest.raises(DuplicateAnalyzerError, match="peak_velocity"):
        load_analyzers(eps)


def _table():
    t = dict(available_analyzers())
    t.update(load_analyzers([ep(n, f"fixtures.plugin_analyzers:{n}")
                             for n in ("peak_velocity", "always_fails", "not_finite", "needs_failing")]))
    return t


def test_analyzers_run_in_dependency_order_and_dependencies_are_added():
    plan = AnalysisPlan.build(["tb_product"], table=_table())
    names = plan.names
    assert set(names) == {"envelope", "bandwidth", "storage_time", "tb_product"}
    assert names.index("envelope") < names.index("bandwidth") < names.index("tb_product")


def test_plugin_parameters_are_validated():
    with pytest.raises(ValueError, match=r"peak_velocity.*scael"):
        AnalysisPlan.build(["peak_velocity"], {"peak_velocity": {"scael": 2}}, table=_table())
    plan = AnalysisPlan.build(["peak_velocity"], {"peak_velocity": {"scale": 2}}, table=_table())
    rec = tbexp.simulate("case2", 8.6, duration=10)
    assert plan.run(rec).metrics["peak_velocity"] == pytest.approx(2 * abs(rec.omega).max())


def test_a_raising_analyzer_is_recorded_and_its_dependents_skipped():
    plan = AnalysisPlan.build(["peak_velocity", "always_fails", "needs_failing", "not_finite"], table=_table())
    res = plan.run(tbexp.simulate("case2", 8.6, duration=10))
    assert "always fails" in res.errors["always_fails"]
    assert res.errors["needs_failing"].startswith("skipped")
    assert "non-finite" in res.errors["not_finite"]
    assert "peak_velocity" in res.metrics and "bad" not in res.metrics


def test_analyze_returns_the_paper_metrics():
    m = tbexp.analyze(tbexp.simulate("case2", 8.6, duration=60))
    for k in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy"):
        assert k in m
    assert m["tb_product_normalized"] == pytest.approx(m["tb_product"] / 1.75)
    assert m["tb_product"] == pytest.approx(m["bandwidth"] * m["storage_time"])


@pytest.mark.integration
def test_example_plugin_installs_and_its_metric_reaches_mlflow(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(ROOT / "plugins" / "tbexp-logdec")], check=True)
    env = dict(os.environ, PYTHONPATH=str(target), MLFLOW_TRACKING_URI="")
    env.pop("MLFLOW_TRACKING_URI")
    runs = tmp_path / "runs"
    cmd = [sys.executable, "-m", "tbexp.cli", "case=case1", "case.angles_deg=[6.0]", "repeats=2",
           "source.duration=40", "figures.enabled=false", "progress=false", f"runs_dir={runs}",
           "analyzers.run=[envelope,bandwidth,storage_time,tb_product,input_energy,log_decrement]",
           "tracking.experiment=plugin-test", f"hydra.run.dir={tmp_path / 'hydra'}"]
    out = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name("plugin-test")
    angle_runs = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'angle'")
    assert len(angle_runs) == 1
    m = angle_runs[0].data.metrics
    assert m["q_factor_n"] == 2
    # Case 1 at 6 deg: per half swing the velocity maxima lose 2 mu / (omega0^2 theta0) to friction
    # and lambda pi / (2 omega0) to viscosity: delta = 2 x 0.01652 per period, Q = pi / delta = 95
    # (the relative loss grows as the amplitude falls, so the fit over 12 maxima gives a little less)
    assert 0.85 * 95.1 < m["q_factor_mean"] < 1.02 * 95.1
