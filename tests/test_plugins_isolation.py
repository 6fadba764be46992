"""A third-party analyzer cannot change what the others see; one that changes memory anyway is failed by name."""

import warnings

import pytest
from fixtures.plugin_packages import on_path, write_dist_info

import tbexp
from tbexp.analyzers.pipeline import AnalysisPlan

BUILTINS = ["envelope", "bandwidth", "storage_time", "tb_product", "impacts"]
ENTRIES = {n: f"fixtures.plugin_analyzers:{n}" for n in ("unlocks_omega", "zeroes_base", "pokes_memory")}


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    write_dist_info(site, "tbexp-hostile", "0.1", ENTRIES)
    with warnings.catch_warnings(), on_path(site):
        yield


@pytest.fixture(scope="module")
def record():
    return tbexp.simulate("case2", 8.6, duration=40.0)


@pytest.fixture(scope="module")
def clean(record):
    return AnalysisPlan.build(BUILTINS).run(record)


@pytest.mark.parametrize("plugin", ["unlocks_omega", "zeroes_base"])
def test_a_plugin_cannot_make_its_input_writable_and_the_builtins_after_it_see_the_record_unchanged(
        plugin, hostile, record, clean):
    omega = record.omega.copy()
    out = AnalysisPlan.build([plugin, *BUILTINS]).run(record)
    assert list(out.errors) == [plugin] and "WRITEABLE" in out.errors[plugin]
    assert {k: out.metrics[k] for k in clean.metrics} == clean.metrics  # bit for bit
    assert clean.metrics["envelope_peaks"] > 10
    assert (record.omega == omega).all()


def test_a_plugin_that_writes_through_raw_addresses_is_failed_by_name(hostile, record):
    rec = tbexp.simulate("case2", 8.6, duration=40.0)  # its own: this plugin zeroes every record it finds
    out = AnalysisPlan.build(["envelope", "pokes_memory", "bandwidth"]).run(rec)
    assert "pokes_memory" in out.errors and "envelope" not in out.errors
    assert "analyzer 'pokes_memory' modified memory it was given to read" in out.errors["pokes_memory"]
    assert "record.omega" in out.errors["pokes_memory"]
