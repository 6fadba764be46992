"""Issue 27, point 7: the small ones (one sample's spread, failed tests in series, slow analyzers, listings)."""

import warnings

import pytest
from fixtures.plugin_packages import on_path, write_dist_info
from helpers import SMALL, compose_cfg

from tbexp.cli.commands.analyzers import describe
from tbexp.experiment.jobs.job import summary_text
from tbexp.experiment.jobs.joblog import job_log
from tbexp.experiment.run.runner import run_study

FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false", "case=case2", "case.angles_deg=[8.6]"]


@pytest.fixture(scope="module")
def two_repeats(tmp_path_factory):
    return run_study(compose_cfg(FAST, runs_dir=tmp_path_factory.mktemp("runs")))


def test_one_sample_has_no_spread_and_the_summary_says_so(tmp_path):
    out = run_study(compose_cfg(FAST + ["repeats=1"], runs_dir=tmp_path))
    text = summary_text(out)
    assert "±n/a" in text and "±0.0000" not in text


def test_the_summary_names_the_slowest_analyzers(two_repeats):
    (line,) = [ln for ln in summary_text(two_repeats).splitlines() if ln.startswith("analyzers, s per test")]
    names = [part.split()[0] for part in line.split(": ", 1)[1].split(", ")]
    assert "envelope" in names and "bandwidth" in names
    r = two_repeats.results[0]
    assert 0 < r.timings["analyzer.envelope"] <= r.timings["analysis"]


def test_a_failed_test_is_in_no_per_repeat_series(two_repeats):
    two_repeats.results[1].errors["qdrift"] = "boom"  # repeat 2 failed
    try:
        jl = job_log(two_repeats, overrides=[], config_yaml="", started=0.0, ended=1.0)
    finally:
        two_repeats.results[1].errors.pop("qdrift")
    series = {r.name.rsplit(" ", 1)[-1]: r for r in jl.runs if r.key.startswith("series")}
    assert series["1"].series["fig4/bandwidth"] and "fig4/bandwidth" not in series["2"].series


def test_a_function_analyzer_without_a_docstring_shows_no_description(tmp_path):
    site = tmp_path / "site"
    write_dist_info(site, "tbexp-nodoc", "0.1", {"always_fails": "fixtures.plugin_analyzers:always_fails"})
    with warnings.catch_warnings(), on_path(site):
        text = describe()
    block = text.split("always_fails  (tbexp-nodoc 0.1)", 1)[1].split("\n\n", 1)[0]
    assert "plain function" not in block and "An analyzer made from" not in block
