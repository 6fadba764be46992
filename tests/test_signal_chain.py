"""The full T-B chain on simulated records: linear oscillator, Case 1, Case 2."""

import math
from functools import cache

import numpy as np
import pytest

import tbexp
from tbexp.signal import time_bandwidth, velocity_acceleration

OMEGA0, MU = 2.8247, 0.0056  # the paper's Case 1 identification
CASE2_GRID = (0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.9, 8.6, 9.6, 11.2)
CASE2_NON_IMPACTING = (0.7, 1.0, 1.2, 1.5)
CASE2_IMPACTING = (3.3, 5.1, 6.9, 8.6, 9.6, 11.2)
CASE1_ANGLES = (0.5, 0.7, 1.0, 1.5, 2.0, 3.3, 5.1, 6.0, 6.9, 8.6, 9.6, 11.2, 13.0, 15.0)


def duration_for(theta0_deg: float) -> float:
    """Long enough for the envelope to reach zero in the record.

    Friction alone stops the motion after θ0 ω0² / (2μ) half-swings of π/ω0 each (an
    upper bound: viscous damping only shortens it); 20% margin plus 10 s.
    """
    half_swings = math.radians(theta0_deg) * OMEGA0**2 / (2 * MU)
    return 1.2 * half_swings * math.pi / OMEGA0 + 10.0


@cache
def analysed(case: str, theta0_deg: float):
    rec = tbexp.simulate(case, theta0_deg, duration=duration_for(theta0_deg), rate=240.0)
    return rec, time_bandwidth(rec.t, rec.omega)


def test_linear_viscous_oscillator_product_is_one():
    lam = 0.05
    rec = tbexp.simulate("case1", 10.0, viscous=lam, friction=0.0, duration=12.0 / lam, rate=240.0)
    res = time_bandwidth(rec.t, rec.omega)
    assert res.tb_product == pytest.approx(1.0, rel=0.01)
    assert res.bandwidth == pytest.approx(lam, rel=0.01)
    assert res.storage_time == pytest.approx(1 / lam, rel=0.01)


def test_case1_records_reach_rest_before_they_end():
    for theta0 in (0.5, 15.0):
        rec, res = analysed("case1", theta0)
        assert rec.events[-1].kind == "stick"
        assert not res.envelope.extended


def test_case1_normalised_product_is_between_0_90_and_1_02():
    values = [analysed("case1", a)[1].tb_product_normalized for a in CASE1_ANGLES]
    assert min(values) >= 0.90 and max(values) <= 1.02, values


def test_case1_normalised_product_decreases_with_initial_angle():
    values = [analysed("case1", a)[1].tb_product_normalized for a in CASE1_ANGLES]
    assert np.all(np.diff(values) < 0), values


def test_case1_raw_product_tends_to_the_friction_limit_at_low_energy():
    limit = 4 * math.sqrt(14 / 11) * (1 - math.exp(-0.5))  # 1.77557, the linear-ramp envelope
    raw = [analysed("case1", a)[1].tb_product for a in (1.0, 0.7, 0.5)]
    assert np.all(np.diff(raw) > 0)  # rising toward the limit as θ0 falls
    assert raw[-1] == pytest.approx(limit, rel=5e-3)


def test_pure_friction_oscillator_product_is_the_ramp_value():
    limit = 4 * math.sqrt(14 / 11) * (1 - math.exp(-0.5))
    rec = tbexp.simulate("case1", 5.0, viscous=0.0, duration=duration_for(5.0), rate=240.0)
    res = time_bandwidth(rec.t, rec.omega)
    assert res.tb_product == pytest.approx(limit, rel=2e-3)


def test_case2_normalised_product_is_below_half_at_impacting_angles():
    for theta0 in CASE2_IMPACTING:
        rec, res = analysed("case2", theta0)
        assert rec.impacts, theta0
        assert res.tb_product_normalized < 0.5, (theta0, res.tb_product_normalized)


def test_case2_equals_case1_at_non_impacting_angles():
    for theta0 in CASE2_NON_IMPACTING:
        rec2, res2 = analysed("case2", theta0)
        _, res1 = analysed("case1", theta0)
        assert not rec2.impacts
        assert res2.tb_product_normalized == pytest.approx(res1.tb_product_normalized, abs=1e-6)


def test_case2_near_input_energy_8e_3_bandwidth_and_storage_time():
    rec, res = analysed("case2", 2.6)
    assert rec.meta["input_energy"] == pytest.approx(8e-3, rel=0.05)
    assert res.bandwidth == pytest.approx(0.22, abs=0.015)
    assert 2.0 <= res.storage_time <= 2.6


def test_chain_from_a_noisy_angle_gives_the_same_product():
    # measured-record path: θ + 0.005° noise → filtered θ' → envelope → T-B product
    rec, res = analysed("case1", 6.0)
    rng = np.random.default_rng(3)
    noisy = rec.theta + rng.normal(scale=math.radians(0.005), size=rec.t.size)
    omega, _ = velocity_acceleration(rec.t, noisy)
    measured = time_bandwidth(rec.t, omega)
    assert measured.tb_product_normalized == pytest.approx(res.tb_product_normalized, rel=5e-3)


def test_peak_refinement_changes_the_product_by_less_than_1e_3():
    for case, theta0 in (("case1", 6.0), ("case2", 6.9), ("case2", 11.2)):
        rec, res = analysed(case, theta0)
        coarse = time_bandwidth(rec.t, rec.omega, refine=False)
        assert abs(coarse.tb_product_normalized - res.tb_product_normalized) < 1e-3
