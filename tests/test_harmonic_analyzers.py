"""The harmonic analyzers: registered like plugins, their metrics follow the physics."""

import math

import pytest

import tbexp
from tbexp.analyzers import AnalysisPlan, available_analyzers

F_FREE = math.sqrt(2.8247**2 - (0.0056 / 2) ** 2) / (2 * math.pi)


def test_harmonic_analyzers_register_through_the_entry_point_group():
    assert {"wavelet", "harmonics"} <= set(available_analyzers())


@pytest.fixture(scope="module")
def case2_metrics():
    rec = tbexp.simulate("case2", 11.2, duration=120.0, settle=5.0)
    return tbexp.analyze(rec, ["tb_product", "wavelet", "harmonics"])


def test_wavelet_ridge_shows_hardening_then_the_free_frequency(case2_metrics):
    m = case2_metrics
    assert m["fundamental_frequency_start"] > 1.3 * F_FREE  # impacts: hardening
    assert m["fundamental_frequency_end"] == pytest.approx(F_FREE, rel=0.01)


def test_second_harmonic_decays_faster_than_the_fundamental_in_case2(case2_metrics):
    m = case2_metrics
    assert m["reconstruction_error"] < 0.10
    assert m["mean_decay_rate"] > 0
    assert not m.get("mean_decay_rate_h2", math.inf) < 1.5 * m["mean_decay_rate_h1"]


def test_eq4_terms_add_up_to_the_squared_bandwidth_of_the_envelope(case2_metrics):
    # eq. (4) is evaluated on the same envelope, with its own spectral moments (pad 8)
    m = case2_metrics
    total = m["eq4_harmonic_term"] + m["eq4_interaction_term"]
    assert total == pytest.approx(m["bandwidth"] ** 2, rel=2e-3)


def test_case3_second_harmonic_gains_energy_early():
    rec = tbexp.simulate("case3", 3.3, duration=120.0, settle=5.0)
    m = tbexp.analyze(rec, ["harmonics"])
    assert m["min_decay_rate_h2"] < 0  # negative decay rate: it gains energy (not clipped)


def test_harmonic_analyzers_produce_their_figures():
    rec = tbexp.simulate("case2", 8.6, duration=60.0, settle=5.0)
    res = AnalysisPlan.build(["wavelet", "harmonics"]).run(rec)
    assert res.ok, res.errors
    figs = res.figures()
    assert {"wavelet_spectrum", "decay_rates", "velocity_envelope"} <= set(figs)
    fig = figs["wavelet_spectrum"]()
    assert len(fig.axes) == 3 and fig.axes[1].get_yscale() == "log"
