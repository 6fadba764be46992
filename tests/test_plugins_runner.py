"""Plugins inside a sweep (in-process): timeouts, cached failures, statistics of failed tests,
tracebacks in the result store, parameters from Hydra (issue 15: P1, P2, P6, P7, P8, P9, P10)."""

import warnings
from pathlib import Path

import pytest
from fixtures.plugin_packages import on_path, write_dist_info
from helpers import SMALL, compose_cfg

from tbexp.errors import ConfigError
from tbexp.experiment.cache.results import ResultStore, TestResult, aggregate, failure_groups, failure_summary
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import DEFAULT_TIMEOUT, prepare

FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false", "case=case2", "case.angles_deg=[8.6]"]
ENTRIES = {n: f"fixtures.plugin_analyzers:{n}" for n in ("sleeps", "always_fails", "hangs", "peak_velocity")}


@pytest.fixture
def fixture_plugins(tmp_path):
    site = tmp_path / "site"
    write_dist_info(site, "tbexp-fixtures", "0.3", ENTRIES)
    with warnings.catch_warnings(), on_path(site):
        yield


def test_a_plugin_parameter_is_set_from_hydra_without_plus(fixture_plugins, tmp_path):
    # P1: the params node is built from the installed analyzers' dataclasses
    study = prepare(compose_cfg(FAST + ["analyzers.run=[peak_velocity]", "analyzers.params.peak_velocity.scale=2"],
                                runs_dir=tmp_path))
    assert study.plan.params["peak_velocity"].scale == 2.0
    assert study.plan.names == ("peak_velocity",)


def test_a_builtin_parameter_is_set_from_hydra_without_plus(tmp_path):
    study = prepare(compose_cfg(FAST + ["analyzers.params.harmonics.n_harmonics=3",
                                        "analyzers.run=[harmonics]"], runs_dir=tmp_path))
    assert study.plan.params["harmonics"].n_harmonics == 3


def test_one_analyzer_runs_alone_with_the_default_parameters_of_the_others(tmp_path):
    # P2: analyzers=default carries tb_product.normalization; it does not run and that is fine
    out = run_study(compose_cfg(FAST + ["analyzers.run=[storage_time]"], runs_dir=tmp_path))
    assert out.study.plan.names == ("envelope", "storage_time")
    assert all(r.ok for r in out.results) and out.rows[0]["storage_time_n"] == 2


def test_a_changed_parameter_of_an_analyzer_that_does_not_run_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"analyzers\.params\.wavelet.*fmin.*does not run"):
        prepare(compose_cfg(FAST + ["analyzers.params.wavelet.fmin=0.2"], runs_dir=tmp_path))


def test_analyzers_disable_switches_a_plugin_off(fixture_plugins, tmp_path):
    with pytest.raises(ConfigError, match=r"'peak_velocity' is disabled"):
        prepare(compose_cfg(FAST + ["analyzers.run=[peak_velocity]", "analyzers.disable=[peak_velocity]"],
                            runs_dir=tmp_path))


def test_the_default_timeout_is_300_s(tmp_path):
    # P7: a hang has a limit without any configuration
    assert prepare(compose_cfg(FAST, runs_dir=tmp_path)).timeout == DEFAULT_TIMEOUT == 300.0


def test_the_timeout_message_names_the_analyzer_that_was_running(fixture_plugins, tmp_path):
    # P7/P10; what completed before the hang is kept
    # 6 s: loading and the T-B chain finish well before it even on a busy machine
    out = run_study(compose_cfg(FAST + ["analyzers.run=[tb_product,hangs]", "timeout=6", "repeats=1"],
                                runs_dir=tmp_path))
    for r in out.results:
        assert "timeout of 6 s while analyzer 'hangs' was running" in r.errors["timeout"]
        assert "bandwidth" in r.metrics
        assert "hangs" in r.tracebacks["timeout"]  # where it hung


def test_a_timed_out_test_is_cached_until_the_timeout_changes(fixture_plugins, tmp_path):
    # P6: failures are cached, but a new timeout retries them
    ov = FAST + ["analyzers.run=[sleeps]", "analyzers.params.sleeps.seconds=1.0", "repeats=1"]
    first = run_study(compose_cfg(ov + ["timeout=0.5"], runs_dir=tmp_path))
    assert "timeout" in first.results[0].errors
    same = run_study(compose_cfg(ov + ["timeout=0.5"], runs_dir=tmp_path))
    assert same.cached == 1 and "timeout" in same.results[0].errors
    longer = run_study(compose_cfg(ov + ["timeout=60"], runs_dir=tmp_path))
    assert longer.cached == 0 and longer.results[0].ok
    assert longer.results[0].metrics["sleeps.slept"] == 1.0


def test_retry_failed_recomputes_a_cached_failure(fixture_plugins, tmp_path):
    ov = FAST + ["analyzers.run=[always_fails]", "repeats=1"]
    run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert run_study(compose_cfg(ov, runs_dir=tmp_path)).cached == 1
    assert run_study(compose_cfg(ov + ["retry_failed=true"], runs_dir=tmp_path)).cached == 0


def test_the_traceback_of_a_failed_test_is_kept_in_the_result_store(fixture_plugins, tmp_path):
    out = run_study(compose_cfg(FAST + ["analyzers.run=[tb_product,always_fails]"], runs_dir=tmp_path))
    r = out.results[0]
    stored = ResultStore(tmp_path / "cache" / "tests").get(r.key)
    assert "Traceback (most recent call last)" in stored.tracebacks["always_fails"]
    assert "RuntimeError: this analyzer always fails" in stored.tracebacks["always_fails"]


def test_failed_tests_do_not_enter_the_per_angle_statistics(fixture_plugins, tmp_path):
    # P9: "tests_ok 0" next to "bandwidth_n 2" was the bug
    out = run_study(compose_cfg(FAST + ["analyzers.run=[tb_product,always_fails]"], runs_dir=tmp_path))
    row = out.rows[0]
    assert row["tests_ok"] == 0 and row["tests_failed"] == 2
    assert row["bandwidth_n"] == 0 and all("bandwidth" in r.metrics for r in out.results)


def test_aggregate_counts_only_the_values_it_averages():
    rs = [TestResult("c", 5.0, i, f"k{i}", metrics={"bandwidth": float(i)}) for i in range(3)]
    rs.append(TestResult("c", 5.0, 3, "k3", metrics={"bandwidth": 100.0}, errors={"qdrift": "ValueError: x"}))
    row = aggregate(rs)[0]
    assert row["bandwidth_n"] == 3 and row["bandwidth_mean"] == 1.0 and row["tests_failed"] == 1
    assert aggregate(rs, required=["bandwidth"])[0]["bandwidth_n"] == 4  # qdrift not required


def test_failures_are_grouped_by_reason_with_counts_and_first_test_ids():
    # P8: the job prints this next to the exit code of the cli
    rs = [TestResult("c", 5.0, i, f"k{i}", errors={"qdrift": f"ValueError: bad (at /x/q.py:{i} in f)"})
          for i in range(5)]
    rs.append(TestResult("c", 6.0, 0, "t", errors={"timeout": "exceeded … (after 3.1 s)", "x": "skipped: …"}))
    assert failure_groups(rs) == [("qdrift: ValueError: bad", 5, ["c/5deg/rep01", "c/5deg/rep02", "c/5deg/rep03"]),
                                  ("timeout: exceeded …", 1, ["c/6deg/rep01"])]
    text = failure_summary(rs)
    assert text.startswith("FAILED: 6 of 6 tests, by reason:") and "5 × qdrift: ValueError: bad" in text


def test_a_job_whose_tests_all_fail_reports_the_count_and_the_reasons(fixture_plugins, tmp_path, caplog):
    import logging

    from tbexp.experiment.jobs.job import run_job

    with caplog.at_level(logging.INFO, logger="tbexp"):
        out = run_job(compose_cfg(FAST + ["analyzers.run=[always_fails]"], runs_dir=tmp_path))
    assert out["failed"] == 2
    assert "2 × always_fails: RuntimeError: this analyzer always fails" in caplog.text


def test_mlflow_gets_the_plugin_versions_its_parameters_and_the_traceback_of_each_failed_test(
        fixture_plugins, tmp_path):
    # P12 and P10: versions as tags, resolved parameters as params, tracebacks on the test runs
    from mlflow.tracking import MlflowClient

    from tbexp.experiment.jobs.job import run_job

    ov = [o for o in FAST if o != "tracking.enabled=false"] + [
        "analyzers.run=[tb_product,peak_velocity,always_fails]", "analyzers.params.peak_velocity.scale=3",
        "tracking.experiment=plugin-tags"]
    run_job(compose_cfg(ov, runs_dir=tmp_path))
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("plugin-tags")
    case = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'case'")[0]
    assert case.data.tags["tbexp.plugin.tbexp-fixtures"] == "0.3"
    assert case.data.tags["tbexp.analyzer.peak_velocity"] == "1 (tbexp-fixtures 0.3)"
    assert case.data.tags["tbexp.analyzer.bandwidth"].startswith("1 (tbexp ")
    assert case.data.params["analyzer.peak_velocity.scale"] == "3.0"
    tests = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'test'")
    assert len(tests) == 2
    for t in tests:
        assert t.data.metrics["peak_velocity.peak_velocity"] > 0 and "bandwidth" in t.data.metrics
        text = client.download_artifacts(t.info.run_id, "traceback.txt", str(tmp_path))
        assert "RuntimeError: this analyzer always fails" in Path(text).read_text()


def test_cached_figures_drawn_by_other_figure_code_are_redrawn(tmp_path, monkeypatch):
    # issue 13: the figure code is part of what a cached figure depends on
    from tbexp.experiment.run import execute

    ov = [o for o in FAST if o != "figures.enabled=false"] + ["figures.curve_points=0", "figures.per_angle=true"]
    first = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert first.results[0].figures and first.results[0].info["figure_code"] == execute.figure_code_version()
    assert run_study(compose_cfg(ov, runs_dir=tmp_path)).cached == 2
    monkeypatch.setattr(execute, "figure_code_version", lambda: "other figure code")
    again = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert again.cached == 1  # the repeat with figures is redone, the other one stands
    assert again.results[0].info["figure_code"] == "other figure code"
