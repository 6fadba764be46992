"""The paper's Case 3 claim with the default magnets, noise-free (docs/physics.md §5)."""

import math

import pytest

import tbexp
from tbexp.model import landscape as L
from tbexp.model.cases import case_model, load_case
from tbexp.paper import case3_claims, noise_free


@pytest.fixture(scope="module")
def claims():
    return case3_claims(case_model("case3"), case_model("case1"), load_case("case3")["angles_deg"])


def test_grid_splits_at_the_impact_onset(claims):
    onset = L.impact_onset(case_model("case3"))
    for c in claims:
        assert (c.impacts > 0) == (c.energy > onset.energy), c


def test_product_above_case1_without_impacts_below_06_with(claims):
    for c in claims:
        assert not c.captured, c
        if c.impacts == 0:
            assert c.product_case3 > c.product_case1, c
        else:
            assert c.product_case3 < 0.6, c
    assert sum(c.impacts == 0 for c in claims) == 5


def test_storage_time_at_1e_2_matches_the_paper():
    m = case_model("case3")
    th = math.degrees(L.release_angle_for_energy(m, 1e-2))
    _, met = noise_free(m, th)
    assert met["n_impacts"] == 0
    assert met["storage_time"] == pytest.approx(15.6, rel=0.15)


def test_radial_and_vertical_ball_moment_agree():
    """The default turns the ball's magnet with the rod; below 10° it changes nothing visible."""
    m_r = case_model("case3")
    m_v = m_r.with_params(**{"magnets.ball_moment": "vertical"})
    assert m_r.magnets[0].ball_moment == "radial"
    for a in (2.9, 6.2):
        p_r = noise_free(m_r, a)[1]["tb_product_normalized"]
        p_v = noise_free(m_v, a)[1]["tb_product_normalized"]
        assert p_r == pytest.approx(p_v, abs=2e-3)


def test_alternative_configs_load_and_hill_in_front():
    alt = case_model("case3_hill_in_front")
    ls = L.landscape(alt)
    assert math.degrees(ls.hill_to_barrier) > 0.25
    assert ls.hill_energy == pytest.approx(1e-2, rel=1e-3)
    ic, dp = case_model("case3_inverse_cube"), case_model("case3").with_params(**{"magnets.ball_moment": "vertical"})
    assert L.equilibrium(ic) == pytest.approx(L.equilibrium(dp), abs=math.radians(0.01))
    g = case_model("case3_gaussian")
    assert L.hill_top(g) is not None
    rec = tbexp.simulate(g, 6.2, duration=60.0, settle=5.0)
    assert [e for e in rec.events if e.kind == "stick"][0].theta < 0  # captured: why it is not the default
