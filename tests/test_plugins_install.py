"""Third-party plugins installed for real (pip), driven through the `tbexp` command (issue 15:
the example plugin's documented commands, P1, P2, P3, P5, P11, P12, the new-analyzer template)."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import code_tree_lock
from fixtures.plugin_packages import pip_install, write_package
from helpers import TBEXP, run_tbexp
from mlflow.tracking import MlflowClient

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["case=case1", "case.angles_deg=[6.0]", "repeats=2", "source.duration=40", "figures.enabled=false",
         "progress=false", "tracking.experiment=plugins"]

pytestmark = pytest.mark.integration


def _env(site=None):
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    if site is not None:
        env["PYTHONPATH"] = str(site)
    return env


def _tbexp(args, cwd, site=None, timeout=600):
    return run_tbexp(*args, cwd=cwd, env=None if site is None else {"PYTHONPATH": str(site)}, timeout=timeout)


def _case_runs(runs: Path, experiment="plugins"):
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name(experiment)
    cases = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'case'",
                               order_by=["attributes.start_time ASC"])
    angles = {c.info.run_id: client.search_runs(  # angle runs are flat, linked to their case run by a tag
        [exp.experiment_id], filter_string=f"tags.`tbexp.kind` = 'angle' and tags.`tbexp.case_run` = '{c.info.run_id}'")[0]
        for c in cases}
    return cases, angles


def test_the_example_plugin_readme_commands_work_verbatim(tmp_path, tmp_path_factory):
    with code_tree_lock(tmp_path_factory, exclusive=True):  # it installs into .venv: no memo test meanwhile
        _readme_commands_work_verbatim(tmp_path)


def _readme_commands_work_verbatim(tmp_path):
    readme = (ROOT / "plugins" / "tbexp-logdec" / "README.md").read_text()
    block = re.search(r"```bash\n(.*?)```", readme, re.S).group(1)
    commands = [line.split("  #")[0].strip() for line in block.splitlines() if line.strip()]
    assert len(commands) == 3 and "analyzers.params.log_decrement.max_peaks=8" in commands[2]  # P1, no '+'
    (tmp_path / ".venv").symlink_to(ROOT / ".venv")  # the commands run from a checkout root
    shutil.copytree(ROOT / "plugins", tmp_path / "plugins", ignore=shutil.ignore_patterns("*.egg-info", "build"))
    env = _env()
    try:
        outs = [subprocess.run(["bash", "-c", c], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
                for c in commands]
    finally:
        subprocess.run([str(ROOT / ".venv" / "bin" / "pip"), "uninstall", "-y", "tbexp-logdec"], capture_output=True)
    for c, out in zip(commands, outs, strict=False):
        assert out.returncode == 0, f"{c}\n{out.stderr[-3000:]}"
    assert "log_decrement  (tbexp-logdec 0.1.0)" in outs[1].stdout
    assert "log_decrement.q_factor  [1]" in outs[1].stdout and "max_peaks = 12" in outs[1].stdout
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'runs' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("tbexp-paper")
    case = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'case'")[0]
    assert case.data.tags["tbexp.plugin.tbexp-logdec"] == "0.1.0"
    assert case.data.params["analyzer.log_decrement.max_peaks"] == "8"
    angle = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'angle'")[0]
    m = angle.data.metrics
    assert m["log_decrement.q_factor_n"] == 2 and "bandwidth_mean" in m
    # Case 1 at 6 deg: per half swing the velocity maxima lose 2 mu / (omega0^2 theta0) to friction
    # and lambda pi / (2 omega0) to viscosity: delta = 2 x 0.01652 per period, Q = pi / delta = 95
    # (the relative loss grows as the amplitude falls, so the fit over 8 maxima gives a little less)
    assert 0.85 * 95.1 < m["log_decrement.q_factor_mean"] < 1.02 * 95.1


QDRIFT = {
    "tbexp_qdrift/__init__.py": '''
        from dataclasses import dataclass
        from tbexp.analyzers import AnalyzerResult, Metric, analyzer
        from .helpers import shifted

        @dataclass(frozen=True)
        class QDriftParams:
            scale: float = 1.0

        @analyzer(name="qdrift", requires=("storage_time",), params=QDriftParams, version="1",
                  metrics=[Metric("drift", "s", "scaled storage time plus an offset")])
        def qdrift(record, upstream, params):
            """Storage time, scaled and shifted by a helper module."""
            return AnalyzerResult(metrics={"drift": params.scale * shifted(upstream["storage_time"].metrics["storage_time"])})
        ''',
    "tbexp_qdrift/helpers.py": "OFFSET = 1.0\n\n\ndef shifted(x):\n    return x + OFFSET\n",
}
SHADOW = {
    "tbexp_shadow/__init__.py": '''
        from tbexp.analyzers import AnalyzerResult, Metric, analyzer

        @analyzer(name="bandwidth", requires=("envelope",), metrics=[Metric("bandwidth", "rad/s", "not the real one")])
        def bandwidth(record, upstream, params):
            return AnalyzerResult(metrics={"bandwidth": 42.0})
        ''',
}
BROKEN = {"tbexp_brokenplug/__init__.py": "import nonexistent_dependency_xyz\n"}


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory):
    src = tmp_path_factory.mktemp("src")
    site = tmp_path_factory.mktemp("site")
    pip_install(site,
                write_package(src, "tbexp-qdrift", "0.1.0", QDRIFT, {"qdrift": "tbexp_qdrift:qdrift"}),
                write_package(src, "tbexp-shadow", "1.0", SHADOW, {"bandwidth": "tbexp_shadow:bandwidth"}),
                write_package(src, "tbexp-brokenplug", "0.1", BROKEN, {"brokenplug": "tbexp_brokenplug:thing"}))
    return src, site


def test_tbexp_analyzers_lists_origin_parameters_metrics_duplicates_and_broken_plugins(plugin_site, tmp_path):
    # P11 (origin, version, parameters, metrics) and P3 (a clash and a broken import stop nothing)
    _, site = plugin_site
    out = _tbexp(["analyzers"], tmp_path, site)
    assert out.returncode == 0, out.stderr[-3000:]
    text = out.stdout
    assert "qdrift  (tbexp-qdrift 0.1.0)" in text and "entry point: tbexp_qdrift:qdrift" in text
    assert "scale = 1.0  (float)" in text and "qdrift.drift  [s]" in text
    assert "bandwidth  (tbexp " in text and "bandwidth  [rad/s]" in text
    assert "tbexp-shadow:bandwidth  (tbexp-shadow 1.0)  [duplicate name: use 'tbexp-shadow:bandwidth']" in text
    assert "brokenplug  FAILED TO IMPORT: ModuleNotFoundError: No module named 'nonexistent_dependency_xyz'" in text
    assert out.stderr.count("skipping analyzer plugin 'brokenplug'") == 1  # warned once


def test_a_broken_plugin_named_in_a_sweep_says_it_failed_to_import(plugin_site, tmp_path):
    _, site = plugin_site
    out = _tbexp(QUICK + ["analyzers.run=[brokenplug]", f"runs_dir={tmp_path / 'runs'}"], tmp_path, site)
    assert out.returncode != 0
    assert "'brokenplug' failed to import: ModuleNotFoundError" in out.stderr + out.stdout
    assert not (tmp_path / "runs" / "cache").exists()  # nothing ran


def test_a_declared_metric_clash_stops_the_job_before_any_test(plugin_site, tmp_path):
    _, site = plugin_site
    out = _tbexp(QUICK + ["analyzers.run=[tb_product,'tbexp-shadow:bandwidth']", f"runs_dir={tmp_path / 'runs'}"],
                 tmp_path, site)
    assert out.returncode != 0
    assert re.search(r"metric 'bandwidth' is declared by both 'bandwidth'.*'tbexp-shadow:bandwidth'",
                     out.stderr + out.stdout)
    assert not (tmp_path / "runs" / "cache").exists()


def test_a_plugin_runs_alone_with_its_parameter_and_a_change_anywhere_in_its_package_or_version_reruns(
        plugin_site, tmp_path):
    # P1 + P2: the plugin alone, its parameter without '+'; P5: a change in a helper module is
    # not served from the cache; P12: its versions are tags of the case run
    src, site = plugin_site
    runs = tmp_path / "runs"
    args = QUICK + ["analyzers.run=[qdrift]", "analyzers.params.qdrift.scale=2", f"runs_dir={runs}"]
    first = _tbexp(args, tmp_path, site)
    assert first.returncode == 0, first.stderr[-3000:]
    helpers = src / "tbexp-qdrift" / "src" / "tbexp_qdrift" / "helpers.py"
    helpers.write_text(helpers.read_text().replace("OFFSET = 1.0", "OFFSET = 5.0"))
    pip_install(site, src / "tbexp-qdrift")
    second = _tbexp(args, tmp_path, site)
    assert second.returncode == 0 and "(0 cached, 0 failed)" in second.stdout, second.stderr[-3000:]
    pyproject = src / "tbexp-qdrift" / "pyproject.toml"
    pyproject.write_text(pyproject.read_text().replace('version = "0.1.0"', 'version = "0.2.0"'))
    pip_install(site, src / "tbexp-qdrift")
    third = _tbexp(args, tmp_path, site)
    assert third.returncode == 0, third.stderr[-3000:]
    cases, angles = _case_runs(runs)
    assert len(cases) == 3
    v1, v1b, v2 = (angles[c.info.run_id].data.metrics for c in cases)
    assert v1b["qdrift.drift_mean"] - v1["qdrift.drift_mean"] == pytest.approx(2 * (5.0 - 1.0))
    assert v1["qdrift.drift_n"] == 2 and v2["qdrift.drift_mean"] == v1b["qdrift.drift_mean"]
    tags = [c.data.tags for c in cases]
    assert [t["tbexp.plugin.tbexp-qdrift"] for t in tags] == ["0.1.0", "0.1.0", "0.2.0"]
    assert tags[2]["tbexp.analyzer.qdrift"] == "1 (tbexp-qdrift 0.2.0)"
    assert cases[0].data.params["analyzer.qdrift.scale"] == "2.0"


def test_the_new_analyzer_template_installs_lists_and_passes_its_own_test(tmp_path):
    out = subprocess.run([*TBEXP, "new-analyzer", "peak_ratio", "--dir", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    pkg = tmp_path / "tbexp-peak-ratio"
    site = tmp_path / "site"
    pip_install(site, pkg)
    listed = _tbexp(["analyzers"], tmp_path, site)
    assert "peak_ratio  (tbexp-peak-ratio 0.1.0)" in listed.stdout and "peak_ratio.first_peak  [rad/s]" in listed.stdout
    test = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(pkg / "tests")],
                          cwd=tmp_path, env=_env(site), capture_output=True, text=True, timeout=300)
    assert test.returncode == 0, test.stdout[-3000:]
    run = _tbexp(QUICK + ["analyzers.run=[peak_ratio]", "analyzers.params.peak_ratio.min_peaks=4",
                          f"runs_dir={tmp_path / 'runs'}", "tracking.enabled=false"], tmp_path, site)
    assert run.returncode == 0, run.stderr[-3000:]
