"""Parameter validation: bad values raise a clear ValueError naming the parameter."""

from __future__ import annotations

import math

import pytest

import tbexp
from tbexp.model import PendulumModel, SolverOptions, case_model, solve_exact, solve_general

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("case", ["case1", "case2"])
@pytest.mark.parametrize("value", [-1.168, 0.0])
def test_non_positive_length_raises(case, value):
    with pytest.raises(ValueError, match="length"):
        tbexp.simulate(case, 5.0, length=value)


@pytest.mark.parametrize("case", ["case1", "case2", "case3"])
@pytest.mark.parametrize("value", [-0.1, 1.01, 2.0, NAN])
def test_restitution_outside_0_1_raises(case, value):
    """Also for Case 1, whose barrier is disabled: a bad override never passes silently."""
    with pytest.raises(ValueError, match="restitution"):
        tbexp.simulate(case, 5.0, restitution=value)


@pytest.mark.parametrize("r", [0.0, 1.0])
def test_restitution_bounds_are_allowed(r):
    assert tbexp.simulate("case2", 5.0, restitution=r, duration=5.0).impacts


@pytest.mark.parametrize("theta0_deg", [0.0, -0.5, -5.0])
def test_release_on_the_barrier_side_raises(theta0_deg):
    with pytest.raises(ValueError, match="theta0.*barrier on the release side"):
        tbexp.simulate("case2", theta0_deg)


def test_barrier_on_the_positive_side_needs_a_negative_release():
    with pytest.raises(ValueError, match="theta0"):
        tbexp.simulate("case2", 5.0, barrier_side=1)
    rec = tbexp.simulate("case2", -5.0, barrier_side=1, duration=10.0)
    assert rec.impacts and rec.impacts[0].theta == pytest.approx(math.asin(0.03 / 1.168), abs=1e-15)


def test_release_from_zero_without_barrier_is_allowed():
    rec = tbexp.simulate("case1", 0.0, duration=1.0)
    assert [e.kind for e in rec.events] == ["stick"]


@pytest.mark.parametrize(
    "name", ["omega0", "viscous", "friction", "length", "clearance", "restitution", "chatter_velocity"]
)
@pytest.mark.parametrize("value", [NAN, INF, -INF])
def test_non_finite_parameter_raises_naming_it(name, value):
    with pytest.raises(ValueError, match=name):
        tbexp.simulate("case2", 5.0, **{name: value})


@pytest.mark.parametrize("name", ["strength", "offset", "lateral", "vertical", "arm"])
def test_non_finite_magnet_parameter_raises_naming_it(name):
    with pytest.raises(ValueError, match=f"magnets.{name}"):
        tbexp.simulate("case3", 5.0, **{f"magnets.{name}": NAN})


def test_non_finite_release_angle_raises():
    with pytest.raises(ValueError, match="theta0"):
        tbexp.simulate("case2", NAN)


@pytest.mark.parametrize("kw", [{"duration": NAN}, {"duration": -1.0}, {"rate": 0.0}, {"rate": INF}])
def test_bad_duration_or_rate_raises(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        tbexp.simulate("case1", 5.0, **kw)


@pytest.mark.parametrize("case, name", [("case2", "damping"), ("case2", "omega"), ("case1", "magnets.strength"),
                                        ("case3", "magnets.nonsense")])
def test_unknown_override_name_raises_naming_it(case, name):
    with pytest.raises(ValueError, match=f"unknown model parameter.*{name}"):
        tbexp.simulate(case, 5.0, **{name: 1.0})


def test_negative_damping_and_friction_raise():
    with pytest.raises(ValueError, match="viscous"):
        tbexp.simulate("case1", 5.0, viscous=-0.001)
    with pytest.raises(ValueError, match="friction"):
        tbexp.simulate("case1", 5.0, friction=-0.001)


def test_overdamped_viscous_raises():
    with pytest.raises(ValueError, match="viscous"):
        PendulumModel.from_params(viscous=6.0)


def test_bad_stiffness_barrier_side_and_solver_raise():
    with pytest.raises(ValueError, match="stiffness"):
        tbexp.simulate("case1", 5.0, stiffness="cubic")
    with pytest.raises(ValueError, match="barrier_side"):
        tbexp.simulate("case2", 5.0, barrier_side=0)
    with pytest.raises(ValueError, match="solver"):
        tbexp.simulate("case1", 5.0, solver="rk4")


def test_clearance_not_below_length_raises():
    with pytest.raises(ValueError, match="clearance"):
        tbexp.simulate("case2", 5.0, clearance=2.0)


def test_clearance_none_removes_the_barrier():
    m = case_model("case2").with_params(clearance=None)
    assert m.barrier is None
    assert tbexp.simulate(m, 11.2).impacts == ()


def test_unknown_case_name_raises():
    with pytest.raises(ValueError, match="case4"):
        tbexp.simulate("case4", 5.0)


@pytest.mark.parametrize("solve", [solve_exact, solve_general])
@pytest.mark.parametrize("kw", [{"duration": -1.0}, {"rate": NAN}, {"omega_init": INF}, {"max_events": 0}])
def test_bad_solver_option_raises_naming_it(solve, kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        solve(case_model("case2"), 0.2, **kw)


@pytest.mark.parametrize("kw", [{"rtol": 0.0}, {"atol": -1e-13}])
def test_bad_tolerance_raises_naming_it(kw):
    with pytest.raises(ValueError, match=next(iter(kw))):
        solve_general(case_model("case2"), 0.2, **kw)


@pytest.mark.parametrize("solve, kw", [(solve_exact, {"rtol": 1e-9}), (solve_general, {"duraton": 5.0}),
                                       (solve_general, {"table_tol": 1e-9})])
def test_unknown_solver_keyword_raises_naming_the_solver_and_keyword(solve, kw):
    with pytest.raises(TypeError, match=rf"^{solve.__name__}\(\) got an unexpected keyword argument '{next(iter(kw))}'$"):
        solve(case_model("case2"), 0.2, **kw)


def test_solver_options_default_to_two_minutes_at_240_hz_from_rest():
    opts = SolverOptions()
    t, t_stop = opts.times()
    assert (opts.duration, opts.rate, opts.omega_init, opts.max_events) == (120.0, 240.0, 0.0, 100_000)
    assert (opts.rtol, opts.atol) == (1e-11, 1e-13)
    assert t.size == 28_801 and t_stop == 120.0 and t[1] == 1 / 240.0
    sol = solve_exact(case_model("case1"), 0.2)
    assert sol.t.size == 28_801 and sol.omega[0] == 0.0


def test_solver_signatures_show_the_solver_options_as_keywords():
    import inspect

    from tbexp.model.exact import solve_exact
    from tbexp.model.fast import solve_fast
    from tbexp.model.general import solve_general
    from tbexp.model.solution import SolverOptions

    for solver, tolerances in ((solve_exact, False), (solve_general, True), (solve_fast, True)):
        params = inspect.signature(solver).parameters
        assert params["duration"].default == SolverOptions().duration
        assert params["rate"].kind is inspect.Parameter.KEYWORD_ONLY
        assert ("rtol" in params) is tolerances
        assert not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
