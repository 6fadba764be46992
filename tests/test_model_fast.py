"""The fast (compiled DOP853) solver against the reference DOP853 path (scipy, rtol 1e-10).

θ must agree to 1e-8 rad; event times to 1e-7 s (a turning point is flat in θ, so its time
is the least well-conditioned number of the reference itself: rtol 1e-10 vs 1e-11 differ by
up to ~1e-8 s there)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

import tbexp
from tbexp.model import PendulumModel, case_model, solve_fast, solve_general
from tbexp.model.fast import torque_table

CASE3_ANGLES = [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]
ALTERNATIVES = ["case3_gaussian", "case3_hill_in_front", "case3_inverse_cube"]


def _agree(model, th_deg, duration=120.0, **kw):
    th0 = math.radians(th_deg)
    fa = solve_fast(model, th0, duration=duration, **kw)
    ref = solve_general(model, th0, duration=duration, rtol=1e-10, atol=1e-12, **kw)
    assert [e.kind for e in fa.events] == [e.kind for e in ref.events]
    dt = max((abs(a.time - b.time) for a, b in zip(fa.events, ref.events, strict=False)), default=0.0)
    return float(np.max(np.abs(fa.theta - ref.theta))), dt


@pytest.mark.parametrize("th_deg", CASE3_ANGLES)
def test_fast_matches_dop853_on_case3_grid_to_1e_8(th_deg):
    d, dt = _agree(case_model("case3"), th_deg)
    assert d <= 1e-8 and dt <= 1e-7


@pytest.mark.parametrize("case", ALTERNATIVES)
@pytest.mark.parametrize("th_deg", [1.9, 4.6, 9.6])
def test_fast_matches_dop853_on_case3_alternatives_to_1e_8(case, th_deg):
    d, dt = _agree(case_model(case), th_deg)
    assert d <= 1e-8 and dt <= 1e-7


def test_fast_matches_dop853_with_sin_stiffness_and_initial_velocity():
    m = case_model("case3").with_params(stiffness="sin")
    d, _ = _agree(m, 0.5, duration=60.0, omega_init=0.2)
    assert d <= 1e-8


def test_fast_matches_exact_on_case2():
    ex = tbexp.simulate("case2", 11.2, solver="exact")
    fa = tbexp.simulate("case2", 11.2, solver="fast")
    assert np.max(np.abs(ex.theta - fa.theta)) <= 1e-8
    assert [e.kind for e in ex.events] == [e.kind for e in fa.events]


def test_auto_picks_fast_for_case3_and_exact_for_cases_1_2():
    assert tbexp.simulate("case3", 4.6, duration=5.0).meta["solver"] == "fast"
    assert tbexp.simulate("case1", 4.6, duration=5.0).meta["solver"] == "exact"
    assert tbexp.simulate("case2", 4.6, duration=5.0).meta["solver"] == "exact"


@dataclass(frozen=True)
class LorentzHill:
    """A conservative term the compiled path does not know: V = H / (1 + ((θ − c)/w)²)."""

    height: float = 0.01
    centre: float = -0.02
    width: float = 0.008

    def potential(self, theta):
        u = (np.asarray(theta) - self.centre) / self.width
        return self.height / (1.0 + u * u)

    def torque(self, theta):
        u = (np.asarray(theta) - self.centre) / self.width
        return 2.0 * self.height * u / (self.width * (1.0 + u * u) ** 2)

    def torque_scalar(self, theta):  # what the reference path needs
        return float(self.torque(theta))


def _lorentz_model():
    base = case_model("case2")
    return PendulumModel(base.stiffness, base.viscous, base.friction, base.length, base.barrier,
                         magnets=(LorentzHill(),), name="lorentz")


@pytest.mark.parametrize("th_deg", [3.0, 8.0])
def test_unknown_force_term_runs_on_the_fast_path_to_1e_8(th_deg):
    d, _ = _agree(_lorentz_model(), th_deg)
    assert d <= 1e-8


def test_tabulation_error_is_below_its_tolerance_and_its_effect_below_1e_10():
    m = case_model("case3")
    lo, hi = math.radians(-1.5), math.radians(10.0)
    coefs, pcoefs, t_lo, h, err, v_lo = torque_table(m, lo, hi, 1e-12)
    x = np.linspace(lo, hi, 200_001)
    i = np.clip(((x - t_lo) / h).astype(int), 0, coefs.shape[0] - 1)
    u = x - (t_lo + i * h)
    c = coefs[i]
    spline = ((c[:, 0] * u + c[:, 1]) * u + c[:, 2]) * u + c[:, 3]
    exact = m.magnets[0].torque(x)
    assert err <= 1e-12 and np.max(np.abs(spline - exact)) <= 2e-12
    # the table's effect on the result: a 100x looser table moves θ by far less than 1e-8 rad
    a = solve_fast(m, math.radians(6.9))
    b = solve_fast(m, math.radians(6.9), table_tol=1e-10)
    assert np.max(np.abs(a.theta - b.theta)) <= 1e-10


@pytest.mark.parametrize("case", ["case3", "case3_gaussian"])
def test_fast_samples_potential_and_acceleration_match_the_model(case):
    m = case_model(case)
    sol = solve_fast(m, math.radians(6.9), duration=30.0)
    assert np.max(np.abs(sol.energies.potential - m.potential(sol.theta))) <= 1e-12
    moving = sol.omega != 0
    alpha = -m.damping * sol.omega + m.static_torque(sol.theta) - m.mu * np.sign(sol.omega)
    assert np.max(np.abs(sol.alpha[moving] - alpha[moving])) <= 1e-11


def test_fast_chatter_and_capture_match_dop853():
    """Barrier behind the hill (δ = 3.2 cm), release just above the hill: trapped, chatter, rest."""
    m = case_model("case3").with_params(clearance=0.032)
    lo, hi = 3.0, 6.0
    for _ in range(30):  # the smallest release angle whose first swing crosses the hill
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if any(
            e.kind == "impact" for e in solve_fast(m, math.radians(mid), duration=1.5).events) else (mid, hi)
    th0 = math.radians(hi + 1e-3)
    fa = solve_fast(m, th0, duration=20.0)
    ref = solve_general(m, th0, duration=20.0)
    assert [e.kind for e in fa.events] == [e.kind for e in ref.events]
    assert [e.kind for e in fa.events][-3:] == ["impact", "contact", "stick"]
    assert np.max(np.abs(fa.theta - ref.theta)) <= 1e-8


def test_fast_max_event_guard_raises_a_clear_runtime_error():
    with pytest.raises(RuntimeError, match="max_events=3"):
        solve_fast(case_model("case3"), math.radians(6.9), max_events=3)


def test_fast_release_inside_the_band_sticks_at_t0():
    m = case_model("case3")
    eq = m.equilibrium()
    sol = solve_fast(m, eq + 1e-5, duration=1.0)
    assert [e.kind for e in sol.events] == ["stick"] and sol.events[0].time == 0.0
    assert np.all(sol.theta == eq + 1e-5) and np.all(sol.omega == 0.0)


def test_jit_falls_back_when_no_cache_dir_is_writable(monkeypatch, tmp_path):
    numba = pytest.importorskip("numba")
    from numba.core import caching, config

    from tbexp.signal import _jit

    # numba's NUMBA_CACHE_DIR locator alone (numba 0.60, the floor, names it _UserProvidedCacheLocator)
    user_provided = getattr(caching, "UserProvidedCacheLocator", None) or caching._UserProvidedCacheLocator
    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [user_provided])
    monkeypatch.setattr(config, "CACHE_DIR", "/proc/tbexp-unwritable")
    monkeypatch.setattr(_jit, "fallback_cache_dir", lambda: str(tmp_path / "cache"))
    with pytest.raises(RuntimeError):
        numba.njit(cache=True)(lambda x: x)  # numba alone refuses

    def twice(x):
        return 2.0 * x

    f = _jit.jit(twice)
    assert f(1.5) == 3.0
    assert config.CACHE_DIR == str(tmp_path / "cache")


def test_fast_solver_runs_with_an_unusable_numba_cache_dir(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": "/proc/tbexp-unwritable"}
    code = ("import math, tbexp; r = tbexp.simulate('case3', 6.9, duration=5.0); "
            "print(r.meta['solver'], len(r.events))")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split()[0] == "fast"
    ref = tbexp.simulate("case3", 6.9, duration=5.0, solver="dop853")
    assert int(out.stdout.split()[1]) == len(ref.events)


@dataclass(frozen=True)
class RippledHill(LorentzHill):
    """A smooth term plus a 3e-11 rad/s² ripple far finer than any table: a noise floor."""

    def torque(self, theta):
        return super().torque(theta) + 3e-11 * np.sin(1.234567e7 * np.asarray(theta))

    def potential(self, theta):
        return super().potential(theta) + 3e-11 / 1.234567e7 * np.cos(1.234567e7 * np.asarray(theta))


@dataclass(frozen=True)
class KinkedTerm(LorentzHill):
    """Not smooth: a kink in the torque at θ = −0.02 rad (a cubic spline cannot reach 1e-10)."""

    def torque(self, theta):
        return 0.01 * np.abs(np.asarray(theta) + 0.02)


def _with_term(term):
    base = case_model("case2")
    return PendulumModel(base.stiffness, base.viscous, base.friction, base.length, base.barrier,
                         magnets=(term,), name="custom-term")


def test_a_term_with_a_noise_floor_is_tabulated_to_its_floor_and_still_agrees():
    m = _with_term(RippledHill())
    sol = solve_fast(m, math.radians(5.0), duration=30.0)
    assert 1e-12 < sol.info["table_error"] <= 1e-10
    ref = solve_fast(_with_term(LorentzHill()), math.radians(5.0), duration=30.0)
    assert np.max(np.abs(sol.theta - ref.theta)) <= 1e-9


def test_a_term_that_cannot_be_tabulated_is_a_clear_error():
    with pytest.raises(ValueError, match="cannot be tabulated.*dop853"):
        solve_fast(_with_term(KinkedTerm()), math.radians(5.0), duration=1.0)
