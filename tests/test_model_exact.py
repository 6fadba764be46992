"""The exact event-driven solver (Cases 1 and 2): closed forms, an independent reference, events."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tbexp
from tbexp.model import PendulumModel, case_model, solve_exact

W0, LAM, MU = 2.8247, 0.0056, 0.0056  # paper's identified values (docs/physics.md §1)
BAND = MU / W0**2


def _linear_torque(th):
    return -W0 * W0 * th


# --- closed forms ---------------------------------------------------------------------------


def test_linear_viscous_matches_closed_form_to_1e_10():
    """μ = 0, no barrier: θ = θ0 e^{−at} (cos ω_d t + a/ω_d sin ω_d t) over 120 s."""
    th0 = math.radians(15.0)
    rec = tbexp.simulate("case1", 15.0, friction=0.0, clearance=None, solver="exact")
    a = LAM / 2
    wd = math.sqrt(W0**2 - a * a)
    t = rec.t
    closed = th0 * np.exp(-a * t) * (np.cos(wd * t) + a / wd * np.sin(wd * t))
    closed_v = -th0 * (W0**2 / wd) * np.exp(-a * t) * np.sin(wd * t)
    assert t[-1] == pytest.approx(120.0)
    assert np.max(np.abs(rec.theta - closed)) <= 1e-10
    assert np.max(np.abs(rec.omega - closed_v)) <= 1e-10


def test_friction_only_stopping_time_matches_closed_form():
    """λ = 0: each half swing takes π/ω0 and loses 2μ/ω0²; rest at the first turning point in the band."""
    mu = 0.05  # a larger μ so that it stops within the record
    band = mu / W0**2
    th0 = math.radians(6.0)
    n_half = math.ceil((th0 / band - 1.0) / 2.0)
    t_stop = n_half * math.pi / W0
    th_stop = (th0 - 2 * n_half * band) * (-1) ** n_half
    rec = tbexp.simulate("case1", 6.0, viscous=0.0, friction=mu, solver="exact")
    stick = [e for e in rec.events if e.kind == "stick"]
    assert len(stick) == 1
    assert abs(stick[0].time - t_stop) <= 1e-9
    assert abs(stick[0].theta - th_stop) <= 1e-12
    assert abs(stick[0].theta) <= band
    # every turning point on the way, exactly
    vz = [e for e in rec.events if e.kind == "velocity_zero"]
    assert len(vz) == n_half
    for j, e in enumerate(vz, start=1):
        assert abs(e.time - j * math.pi / W0) <= 1e-9
        assert abs(abs(e.theta) - (th0 - 2 * j * band)) <= 1e-12


# --- against an independent scipy reference -------------------------------------------------


@pytest.mark.parametrize("case, th_deg", [("case1", 15.0), ("case2", 11.2)])
def test_exact_matches_scipy_dop853_reference_to_1e_8(reference, case, th_deg):
    model = case_model(case)
    rec = tbexp.simulate(case, th_deg, solver="exact")
    ts, th_ref, om_ref, ev_ref = reference(
        _linear_torque, LAM, MU, math.radians(th_deg), barrier=model.barrier_angle,
        r=0.6, side=-1, duration=120.0, rate=240.0, rtol=1e-12, atol=1e-14,
    )
    assert np.array_equal(ts, rec.t)
    err = np.max(np.abs(rec.theta - th_ref))
    assert err <= 1e-8, err
    # same event sequence (kinds), event times to 1e-7 s
    kinds = [e.kind for e in rec.events]
    assert kinds == [e[0] for e in ev_ref]
    assert max(abs(e.time - r[1]) for e, r in zip(rec.events, ev_ref, strict=False)) <= 1e-7


def test_exact_with_initial_velocity_matches_reference(reference):
    model = case_model("case2")
    th0, w_init = math.radians(0.5), -0.3  # thrown toward the barrier from inside the no-impact range
    t, theta, omega, _alpha, events, energies = solve_exact(model, th0, duration=30.0, omega_init=w_init)
    ts, th_ref, _om, ev_ref = reference(_linear_torque, LAM, MU, th0, barrier=model.barrier_angle,
                                        duration=30.0, omega_init=w_init)
    assert events[0].kind == "impact"
    assert np.max(np.abs(theta - th_ref)) <= 1e-8
    assert [e.kind for e in events] == [e[0] for e in ev_ref]
    total = energies.total
    assert total[0] == pytest.approx(0.5 * w_init**2 + 0.5 * W0**2 * th0**2, rel=1e-15)
    assert np.max(np.abs(total - total[0])) <= 1e-9 * total[0]


# --- impacts ----------------------------------------------------------------------------------


@pytest.mark.parametrize("r", [0.6, 0.25, 1.0])
def test_every_impact_reverses_velocity_with_ratio_exactly_r_at_the_barrier_angle(r):
    rec = tbexp.simulate("case2", 11.2, restitution=r, solver="exact")
    thc = case_model("case2").barrier_angle
    imps = rec.impacts
    assert len(imps) >= 2
    for e in imps:
        assert e.omega_before < 0 < e.omega_after
        assert e.omega_after == -r * e.omega_before
        assert abs(e.theta - thc) <= 1e-12
    # never past the barrier between samples
    assert np.min(rec.theta) >= thc - 1e-12


def test_impact_within_the_first_half_swing():
    """θ0 = 1.6°: the very first swing reaches the barrier (amplitude 1.6° − 2μ/ω0² > 1.47°)."""
    rec = tbexp.simulate("case2", 1.6, solver="exact")
    first = rec.events[0]
    assert first.kind == "impact"
    assert first.time < math.pi / W0
    assert abs(first.theta - case_model("case2").barrier_angle) <= 1e-12


# --- Coulomb sticking ----------------------------------------------------------------------


@pytest.mark.parametrize("case, th_deg", [("case1", 1.0), ("case2", 3.3), ("case2", 11.2)])
def test_final_rest_angle_lies_inside_the_friction_band(case, th_deg):
    rec = tbexp.simulate(case, th_deg, solver="exact", duration=200.0)
    last = rec.events[-1]
    assert last.kind == "stick"
    assert abs(last.theta) <= BAND
    assert np.all(rec.theta[rec.t >= last.time] == last.theta)
    assert np.all(rec.omega[rec.t >= last.time] == 0.0)


@pytest.mark.parametrize("th0", [0.0, 0.5 * BAND, BAND, -BAND])
def test_release_inside_or_at_the_dead_band_sticks_at_t0(th0):
    model = case_model("case1")
    t, theta, omega, alpha, events, _e = solve_exact(model, th0, duration=2.0)
    assert [e.kind for e in events] == ["stick"]
    assert events[0].time == 0.0 and events[0].theta == th0
    assert np.all(theta == th0) and np.all(omega == 0.0) and np.all(alpha == 0.0)


# --- Case 2 impact threshold ------------------------------------------------------------------


@pytest.mark.parametrize("th_deg", [0.7, 1.0, 1.2, 1.5])
def test_case2_no_impact_up_to_1p5_deg(th_deg):
    assert tbexp.simulate("case2", th_deg, solver="exact").impacts == ()


@pytest.mark.parametrize("th_deg", [1.6, 1.7, 3.3, 5.1, 11.2])
def test_case2_impacts_from_1p6_deg(th_deg):
    assert len(tbexp.simulate("case2", th_deg, solver="exact").impacts) >= 1


# --- grid, record end, types ----------------------------------------------------------------


def test_duration_not_a_multiple_of_the_sample_interval_never_samples_past_the_end():
    """Samples stop at ⌊duration·rate⌋/rate and nothing is extrapolated past the last event."""
    ref = tbexp.simulate("case2", 11.2, solver="exact")
    # an impact late in a sample interval: the old grid rounded the last sample past it
    imp = next(e for e in ref.impacts if (e.time * 240) % 1 > 0.6)
    k = math.floor(imp.time * 240)
    duration = (k + 0.55) / 240
    for solver in ("exact", "general"):
        rec = tbexp.simulate("case2", 11.2, duration=duration, solver=solver)
        assert rec.t[-1] <= duration and len(rec.t) == k + 1
        assert np.min(rec.theta) >= case_model("case2").barrier_angle - 1e-12
        assert np.max(np.abs(rec.theta - ref.theta[: k + 1])) <= 1e-9
        assert all(e.time <= duration for e in rec.events)


def test_events_after_the_record_end_are_dropped():
    rec = tbexp.simulate("case1", 15.0, solver="exact")
    assert all(e.time <= rec.t[-1] for e in rec.events)


def test_event_fields_are_plain_python_floats():
    for solver in ("exact", "general"):
        rec = tbexp.simulate("case2", 3.3, solver=solver, duration=30.0)
        for e in rec.events:
            for name in ("time", "theta", "omega_before", "omega_after"):
                assert type(getattr(e, name)) is float, (solver, e)


def test_restitution_zero_plastic_impact_ends_in_contact_and_release():
    """r = 0: the ball stays on the barrier; gravity (linear, no magnets) pulls it back off."""
    rec = tbexp.simulate("case2", 5.1, restitution=0.0, solver="exact", duration=60.0)
    thc = case_model("case2").barrier_angle
    first = rec.impacts[0]
    assert first.omega_after == 0.0
    i = rec.events.index(first)
    assert rec.events[i + 1].kind == "contact" and rec.events[i + 1].theta == thc
    assert rec.events[-1].kind == "stick" and abs(rec.events[-1].theta) <= BAND
    e = rec.energies.total
    assert np.max(np.abs(e - e[0])) <= 1e-9 * e[0]


def test_exact_solver_refuses_a_nonlinear_model():
    with pytest.raises(ValueError, match="linear"):
        tbexp.simulate("case3", 5.0, solver="exact")


def test_exact_max_event_guard_raises():
    with pytest.raises(RuntimeError, match="max_events=3"):
        tbexp.simulate("case2", 11.2, solver="exact", max_events=3)


def test_model_is_from_params_equivalent_to_case2():
    m = PendulumModel.from_params(clearance=0.03, restitution=0.6)
    a = tbexp.simulate(m, 11.2)
    b = tbexp.simulate("case2", 11.2)
    assert np.array_equal(a.theta, b.theta)


def test_a_segment_starting_after_the_last_sample_is_handled():
    # a grazing first swing: an event between the last sample and the record's end
    # (found by the Case 3 onset bisection); grazing makes the two solvers' event lists
    # legitimately differ, so the check is the exact solver's own consistency
    import numpy as np

    import tbexp

    rec = tbexp.simulate("case2", 1.5569562809503825, duration=4.44874521696434, rate=50)
    assert rec.t.size == int(np.floor(4.44874521696434 * 50)) + 1
    e = rec.energies.total
    assert np.max(np.abs(e - e[0])) / e[0] < 1e-9
    assert all(ev.time <= 4.44874521696434 for ev in rec.events)
