"""The solvers for nonlinear force terms (fast by default, dop853 the reference): agreement,
sin stiffness, Case 3 chatter and capture."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tbexp
from tbexp.model import case_model, solve_general

W0, LAM, MU = 2.8247, 0.0056, 0.0056


def _balance(rec):
    e = rec.energies.total
    return float(np.max(np.abs(e - e[0])) / e[0])


@pytest.mark.parametrize("th_deg", [1.6, 3.3, 11.2])
def test_general_agrees_with_exact_on_case2_to_1e_8(th_deg):
    ex = tbexp.simulate("case2", th_deg, solver="exact")
    ge = tbexp.simulate("case2", th_deg, solver="general")
    assert np.max(np.abs(ex.theta - ge.theta)) <= 1e-8
    assert [e.kind for e in ex.events] == [e.kind for e in ge.events]
    assert max(abs(a.time - b.time) for a, b in zip(ex.events, ge.events, strict=False)) <= 1e-8


def test_general_with_initial_velocity_agrees_with_exact():
    from tbexp.model import solve_exact

    m = case_model("case2")
    a = solve_exact(m, math.radians(0.5), duration=30.0, omega_init=-0.3)
    b = solve_general(m, math.radians(0.5), duration=30.0, omega_init=-0.3)
    assert np.max(np.abs(a[1] - b[1])) <= 1e-8
    assert [e.kind for e in a[4]] == [e.kind for e in b[4]]


def test_sin_stiffness_energy_balance_to_1e_7():
    rec = tbexp.simulate("case2", 11.2, stiffness="sin")
    assert rec.meta["solver"] == "fast"
    assert _balance(rec) <= 1e-7
    # the input energy is ω0²(1 − cos θ0)
    assert rec.energies.total[0] == pytest.approx(W0**2 * (1 - math.cos(math.radians(11.2))), rel=1e-14)


def test_sin_stiffness_matches_an_independent_solve_ivp(reference):
    th0 = math.radians(11.2)
    rec = tbexp.simulate("case2", 11.2, stiffness="sin", duration=60.0)
    ts, th_ref, _om, ev_ref = reference(
        lambda th: -W0 * W0 * math.sin(th), LAM, MU, th0,
        barrier=case_model("case2").barrier_angle, duration=60.0,
    )
    assert np.max(np.abs(rec.theta - th_ref)) <= 1e-8
    assert [e.kind for e in rec.events] == [e[0] for e in ev_ref]


def test_case3_energy_balance_and_impacts_at_barrier():
    rec = tbexp.simulate("case3", 6.9)
    thc = case_model("case3").barrier_angle
    assert _balance(rec) <= 1e-7
    assert len(rec.impacts) >= 1
    for e in rec.impacts:
        assert e.theta == thc
        assert e.omega_after == -0.6 * e.omega_before
    assert np.min(rec.theta) >= thc - 1e-12


def _hill_crossing_threshold(overrides, lo=3.0, hi=6.0, iters=30):
    """Smallest release angle (deg) whose first swing crosses the magnets' hill and impacts."""
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if tbexp.simulate("case3", mid, duration=1.5, **overrides).impacts:
            hi = mid
        else:
            lo = mid
    return hi


def test_case3_chatter_accumulates_impacts_then_captures_on_the_barrier():
    """Barrier moved behind the hill (δ = 3.2 cm): a release just above the hill energy is
    trapped between hill and barrier; impacts accumulate (chatter) and it rests on the barrier."""
    ov = {"clearance": 0.032}
    model = case_model("case3").with_params(**ov)
    thc = model.barrier_angle
    th0 = _hill_crossing_threshold(ov) + 1e-3
    rec = tbexp.simulate("case3", th0, duration=20.0, **ov)
    imps = rec.impacts
    assert len(imps) >= 10
    times = np.array([e.time for e in imps])
    gaps = np.diff(times)
    assert np.all(gaps[1:] < gaps[:-1])  # accumulating
    assert all(e.theta == thc and e.omega_after == -0.6 * e.omega_before for e in imps)
    kinds = [e.kind for e in rec.events]
    assert kinds[-3:] == ["impact", "contact", "stick"]
    contact, stick = rec.events[-2], rec.events[-1]
    assert abs(contact.omega_before) < 1e-6 and contact.omega_after == 0.0
    assert stick.theta == thc and stick.time == contact.time
    tq = float(model.static_torque(thc))
    assert tq * model.barrier.side > 0  # the static torque pushes into the barrier
    after = rec.t >= stick.time
    assert np.all(rec.theta[after] == thc) and np.all(rec.omega[after] == 0.0)
    assert np.min(rec.theta) >= thc - 1e-12
    assert _balance(rec) <= 1e-7


def test_case3_plastic_impact_r0_captures_on_the_barrier():
    model = case_model("case3")
    thc = model.barrier_angle
    rec = tbexp.simulate("case3", 5.0, restitution=0.0, duration=20.0)
    assert [e.kind for e in rec.events][-3:] == ["impact", "contact", "stick"]
    assert rec.impacts[0].omega_after == 0.0
    assert rec.events[-1].theta == thc
    assert float(model.static_torque(thc)) * model.barrier.side > 0
    assert _balance(rec) <= 1e-7


def test_zero_chatter_threshold_still_terminates():
    ov = {"clearance": 0.032, "chatter_velocity": 0.0}
    th0 = _hill_crossing_threshold({"clearance": 0.032}) + 1e-3
    rec = tbexp.simulate("case3", th0, duration=20.0, max_events=10_000, **ov)
    assert rec.events[-1].kind == "stick"
    assert rec.events[-1].theta == case_model("case3").with_params(**ov).barrier_angle


def test_max_event_guard_raises_a_clear_runtime_error():
    with pytest.raises(RuntimeError, match="max_events=3"):
        tbexp.simulate("case3", 6.9, max_events=3)


def test_case3_equilibria_hill_in_front_of_the_barrier():
    m = case_model("case3")
    stable, unstable = m.equilibria()
    thc = m.barrier_angle
    assert stable.size == 1 and unstable.size == 1  # the one behind the barrier is unreachable
    eq, hill = stable[0], unstable[0]
    assert thc < hill < 0 < eq
    assert math.degrees(eq) == pytest.approx(1.1, abs=0.05)  # docs/physics.md §5
    for x in (eq, hill):
        assert abs(float(m.static_torque(x))) <= 1e-12
    h = 1e-6
    assert m.static_torque(eq + h) < 0 < m.static_torque(eq - h)  # well
    assert m.static_torque(hill - h) < 0 < m.static_torque(hill + h)  # hill top
    assert m.equilibrium() == eq
    assert m.input_energy(eq) == 0.0


def test_equilibria_without_magnets_is_the_single_rest_point():
    stable, unstable = case_model("case1").equilibria()
    assert stable.tolist() == [0.0] and unstable.size == 0


def test_case3_rest_uses_the_total_static_torque():
    """A stick anywhere satisfies |gravity + magnets| ≤ μ (or rests on the barrier pushed into it)."""
    m = case_model("case3")
    for th in (2.3, 4.6, 9.6):
        last = tbexp.simulate("case3", th, duration=200.0).events[-1]
        assert last.kind == "stick"
        tq = float(m.static_torque(last.theta))
        assert abs(tq) <= MU or (last.theta == m.barrier_angle and tq * m.barrier.side > 0)


def test_general_release_inside_the_band_sticks_at_t0():
    m = case_model("case3")
    eq = m.equilibrium()
    t, theta, omega, alpha, events, _e = solve_general(m, eq + 1e-5, duration=1.0)
    assert [e.kind for e in events] == ["stick"] and events[0].time == 0.0
    assert np.all(theta == eq + 1e-5) and np.all(omega == 0.0)
