"""Finite magnets (magpylib) for Case 3: far field, smoothness, energy, config dispatch."""

import math

import numpy as np
import pytest

from tbexp import simulate
from tbexp.model.cases import load_case
from tbexp.model.finite_magnets import MU0, FiniteMagnets
from tbexp.model.pendulum import PendulumModel

PAIR = {"ball_diameter": 0.0127, "ball_height": 0.00635}  # the case3_magpylib magnets


def distances(m: FiniteMagnets, theta):
    """Distance (m) between the ball magnet's centre and the nearest stack's centre."""
    px, py = m.arm * np.sin(theta), -m.arm * np.cos(theta)
    planar = np.hypot(px + m.offset, py + m.arm + m.vertical)
    return np.hypot(planar, m.lateral if m.stacks == 2 else 0.0)


def magnet_size(m: FiniteMagnets) -> float:
    return max(m.stack_count * m.stack_height, m.stack_diameter, m.ball_diameter, m.ball_height)


@pytest.fixture(scope="module")
def case_model():
    return PendulumModel.from_config(load_case("case3_magpylib"))


@pytest.mark.parametrize(
    "params",
    [PAIR, {**PAIR, "ball_moment": "vertical"}, {**PAIR, "shape": "cuboid", "lateral": 0.05},
     {**PAIR, "stacks": 1, "lateral": 0.0, "vertical": 0.03}],
    ids=["radial", "vertical", "cuboid", "one-stack"],
)
def test_far_field_agrees_with_dipoles_within_one_percent(params):
    m = FiniteMagnets(**params, table_points=64)
    th = np.linspace(-0.6, 0.6, 241)
    far = distances(m, th) >= 10 * magnet_size(m)
    assert far.sum() > 100
    finite = m.compute_torque(th[far])
    dipole = m.equivalent_dipole().torque(th[far])
    assert np.max(np.abs(finite / dipole - 1)) <= 0.01


def test_equivalent_dipole_strength_is_the_moments_closed_form():
    m = FiniteMagnets(**PAIR)
    ms = 1.32 / MU0 * 2 * math.pi * 0.00635**2 * 0.0127
    mb = 1.32 / MU0 * math.pi * 0.00635**2 * 0.00635
    assert m.dipole_strength == pytest.approx(MU0 * ms * mb / (4 * math.pi * 0.770), rel=1e-12)
    assert m.dipole_strength == pytest.approx(3.71e-7, rel=0.01)  # the dipole default's C


def test_repulsion_pushes_the_ball_away_from_the_block(case_model):
    tq = case_model.magnets[0].torque(np.radians([-1.0, 0.0, 1.0]))
    assert np.all(tq > 0)


def test_table_matches_magpylib_between_knots(case_model):
    m = case_model.magnets[0]
    tab = m.table()
    mid = 0.5 * (tab.grid[:-1] + tab.grid[1:])[::40]
    direct = m.compute_torque(mid)
    assert np.max(np.abs(m.torque(mid) - direct)) <= 1e-5 * np.max(np.abs(tab.values))


def test_torque_derivatives_are_continuous_across_the_knots(case_model):
    m = case_model.magnets[0]
    tab = m.table()
    knots = tab.grid[1:-1]
    h = 1e-10
    for order in (0, 1, 2):  # torque, stiffness, its slope: the spline is C4
        left = tab.spline(knots - h, order)
        right = tab.spline(knots + h, order)
        scale = np.max(np.abs(tab.spline(knots, order)))
        assert np.max(np.abs(left - right)) <= 1e-6 * scale, order
    assert np.allclose(m.stiffness(knots), -tab.spline(knots, 1))


def test_torque_is_minus_the_potential_gradient(case_model):
    m = case_model.magnets[0]
    th = np.linspace(-0.7, 0.7, 57)  # inside and outside the table
    h = 1e-6
    num = -(m.potential(th + h) - m.potential(th - h)) / (2 * h)
    assert np.allclose(num, m.torque(th), rtol=1e-6, atol=1e-9 * np.max(np.abs(m.torque(th))))


def test_torque_and_potential_continuous_at_the_table_ends(case_model):
    m = case_model.magnets[0]
    for edge in (-m.span, m.span):
        a, b = m.torque(edge - 1e-12), m.torque(edge + 1e-12)
        assert a == pytest.approx(b, rel=1e-9)
        assert m.potential(edge - 1e-12) == pytest.approx(m.potential(edge + 1e-12), rel=1e-9)


def test_scalar_torque_equals_the_vectorised_one(case_model):
    m = case_model.magnets[0]
    th = np.linspace(-0.8, 0.8, 401)
    f = m.torque_function()
    assert np.allclose([f(x) for x in th], m.torque(th), rtol=1e-13, atol=1e-18)


def test_table_is_cached_per_configuration(case_model):
    m = case_model.magnets[0]
    assert m.table() is FiniteMagnets(**{f: getattr(m, f) for f in m.__dataclass_fields__}).table()


def test_energy_conserved_without_damping(case_model):
    model = case_model.with_params(viscous=0.0, friction=0.0, restitution=1.0)
    rec = simulate(model, 6.0, duration=30.0, solver="general")
    assert rec.meta["model"].magnets[0] is case_model.magnets[0]
    e = rec.energies
    assert sum(ev.kind == "impact" for ev in rec.events) > 10
    mech = e.kinetic + e.potential
    e_in = model.input_energy(math.radians(6.0))
    assert np.max(np.abs(mech - mech[0])) <= 1e-8 * e_in


def test_energy_balance_holds_with_damping_and_impacts(case_model):
    rec = simulate(case_model, 6.0, duration=60.0, solver="general")
    total = rec.energies.total
    assert np.max(np.abs(total - total[0])) <= 1e-8 * rec.meta["input_energy"]


def test_config_dispatch_and_bad_keys():
    cfg = load_case("case3_magpylib")
    assert isinstance(PendulumModel.from_config(cfg).magnets[0], FiniteMagnets)
    cfg["magnets"]["strenght"] = 1.0
    with pytest.raises(ValueError, match="strenght"):
        PendulumModel.from_config(cfg)


@pytest.mark.parametrize(
    "bad, key",
    [({"shape": "sphere"}, "shape"), ({"lateral": 0.005}, "pass through"), ({"stack_count": 0}, "stack_count"),
     ({"inertia": -1.0}, "inertia"), ({"span": 2.0}, "span")],
)
def test_invalid_parameters_name_the_key(bad, key):
    with pytest.raises(ValueError, match=key):
        FiniteMagnets(**{**PAIR, **bad})
