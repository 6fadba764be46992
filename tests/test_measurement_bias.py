"""The measurement chain's bias on the T-B product and the "model as measured" curve (issue 18)."""

import pytest

from tbexp.design.measurement_bias import STEPS, chain_step, grid_check


@pytest.fixture(scope="module")
def steps_at_11_2():
    return {name: chain_step("case2", 11.2, step, repeats=8, seed=0) for name, step in STEPS.items()}


def test_the_10_hz_filter_is_the_step_that_biases_case2(steps_at_11_2):
    s = steps_at_11_2
    ideal = s["ideal (exact θ')"].mean
    assert ideal == pytest.approx(0.420, abs=0.002)
    assert s["full chain (the simulated measurements)"].mean == pytest.approx(0.451, abs=0.003)
    # differentiation alone changes nothing; the low-pass adds +0.032
    assert abs(s["differentiated, unfiltered"].mean - ideal) < 1e-3
    assert s["differentiated + 10 Hz filter (model as measured)"].mean - ideal == pytest.approx(0.032, abs=0.004)
    # the scatter of release and restitution shifts the mean by less than its own error
    for name in ("release scatter only", "restitution scatter only"):
        assert abs(s[name].mean - ideal) < 0.002, name


def test_the_filter_widens_the_bandwidth_more_than_the_storage_time(steps_at_11_2):
    ideal = steps_at_11_2["ideal (exact θ')"]
    meas = steps_at_11_2["differentiated + 10 Hz filter (model as measured)"]
    assert meas.bandwidth / ideal.bandwidth - 1 == pytest.approx(0.058, abs=0.01)
    assert meas.storage_time / ideal.storage_time - 1 == pytest.approx(0.018, abs=0.01)


def check_grid(case):
    rows = grid_check(case, repeats=8, seed=0)
    for r in rows:
        # within the repeats' 2-sigma band at every grid angle (8 repeats: the 1-sigma bar is a
        # 68 % band, and camera noise leaves a second, smaller bias: docs/reproducing-the-paper.md)
        assert abs(r["mean"] - r["as_measured"]) <= 2 * r["std"], r
    return rows


def test_model_as_measured_passes_through_the_case2_repeats():
    rows = check_grid("case2")
    high = [r for r in rows if r["theta0_deg"] >= 6.9]
    # where the filter's bias dominates, the ideal curve misses the bars that the measured one hits
    assert all(abs(r["mean"] - r["ideal"]) > 2 * r["std"] for r in high)
    assert sum(r["inside"] for r in rows) >= 7


@pytest.mark.slow
def test_model_as_measured_passes_through_the_case1_repeats():
    rows = check_grid("case1")
    assert all(r["as_measured"] == pytest.approx(r["ideal"], abs=1e-3) for r in rows)  # smooth θ': no filter bias
