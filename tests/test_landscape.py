"""Landscape tools against closed forms and independent numerics (tbexp.model.landscape)."""

import math

import pytest

import tbexp
from tbexp.model import landscape as L
from tbexp.model.cases import case_model

W0 = 2.8247


def test_linear_case_closed_forms():
    m = case_model("case1")
    assert L.equilibrium(m) == 0.0
    assert L.small_amplitude_frequency(m) == pytest.approx(W0, rel=1e-8)
    for e in (1e-4, 1e-2, 0.1):
        assert L.conservative_period(m, e) == pytest.approx(2 * math.pi / W0, rel=1e-9)
    assert L.hill_top(m) is None and L.critical_energy(m) is None
    assert L.release_angle_for_energy(m, 1e-2) == pytest.approx(math.sqrt(2e-2) / W0, rel=1e-12)
    (lo, hi), = L.rest_intervals(m)
    assert hi == pytest.approx(0.0056 / W0**2, rel=1e-3) and lo == pytest.approx(-hi, rel=1e-3)


def test_barrier_critical_energy_and_vibro_impact_period():
    m = case_model("case2")
    b = math.asin(0.03 / 1.168)
    assert L.critical_energy(m) == pytest.approx(0.5 * W0**2 * b**2, rel=1e-12)
    assert L.barrier_contact_torque(m) == pytest.approx(W0**2 * b, rel=1e-12)
    assert not L.barrier_holds(m)
    for e in (5e-3, 2e-2):  # elastic reflection: T = (π + 2 asin(b / A)) / ω0
        A = math.sqrt(2 * e) / W0
        assert L.conservative_period(m, e) == pytest.approx((math.pi + 2 * math.asin(b / A)) / W0, rel=1e-8)


def test_magnets_off_is_case1():
    m3 = case_model("case3").with_params(**{"magnets.strength": 0.0})
    assert L.equilibrium(m3) == pytest.approx(0.0, abs=1e-12)
    assert L.small_amplitude_frequency(m3) == pytest.approx(W0, rel=1e-6)
    assert L.frequency_at_energy(m3, 1e-3) == pytest.approx(W0 / (2 * math.pi), rel=1e-8)


def test_case3_landscape_consistency():
    m = case_model("case3")
    ls = L.landscape(m)
    eq, top = ls.equilibrium, ls.hill_top
    assert math.degrees(eq) == pytest.approx(1.104, abs=2e-3)
    assert m.barrier_angle < top < 0 < eq
    assert float(m.static_torque(top)) == pytest.approx(0.0, abs=1e-9)
    assert L.curvature(m, top) < 0 < L.curvature(m, eq)
    assert ls.small_amplitude_frequency_hz == pytest.approx(0.634, abs=1e-3)
    assert ls.critical_energy == pytest.approx(ls.hill_energy)
    # small energies: the quadrature frequency tends to the curvature's
    assert L.frequency_at_energy(m, 1e-6) == pytest.approx(ls.small_amplitude_frequency_hz, rel=2e-3)
    # softening: the frequency falls as the energy grows below the hill
    f = L.frequency_energy_curve(m, [1e-3, 5e-3, 9.9e-3])
    assert f[0] > f[1] > f[2]


def test_period_matches_undamped_simulation():
    """Quadrature period vs the DOP853 solver's turning points (independent numerics)."""
    m = case_model("case3").with_params(viscous=0.0, friction=0.0, clearance=0.3)
    e = 5e-3
    th0 = L.release_angle_for_energy(m, e)
    rec = tbexp.simulate(m, math.degrees(th0), duration=12.0, rate=240.0)
    tz = [ev.time for ev in rec.events if ev.kind == "velocity_zero"]
    period = (tz[4] - tz[0]) / 2.0
    assert period == pytest.approx(L.conservative_period(m, e), rel=1e-6)


def test_impact_onset_brackets_the_first_impact():
    m = case_model("case3")
    on = L.impact_onset(m, tol_deg=1e-3)
    assert on.energy > L.critical_energy(m)  # friction and damping cost energy on the way
    hit = lambda a: any(ev.kind == "impact" for ev in tbexp.simulate(m, a, duration=5.0, solver="general").events)  # noqa: E731
    assert hit(on.theta0_deg + 2e-3) and not hit(on.theta0_deg - 2e-3)
    assert on.theta0_deg == pytest.approx(3.550, abs=2e-3)
