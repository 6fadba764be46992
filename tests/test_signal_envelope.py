"""The velocity envelope: maxima, Akima spline, left and right extensions, errors."""

import math

import numpy as np
import pytest

from tbexp.signal import envelope, velocity_maxima

W = 2.8247  # rad/s, the pendulum's ω0


def damped(lam=0.2, rate=240.0, duration=40.0, amp=0.1):
    """θ' of a linear viscous oscillator released from rest: peaks on C e^{-λt/2}."""
    t = np.arange(0.0, duration, 1.0 / rate)
    wd = math.sqrt(W**2 - lam**2 / 4)
    return t, -amp * (W**2 / wd) * np.exp(-lam * t / 2) * np.sin(wd * t)


def ramp_velocity(rate=240.0, duration=30.0, v0=0.2, T=25.0):
    t = np.arange(0.0, duration, 1.0 / rate)
    return t, v0 * np.clip(1 - t / T, 0, None) * np.cos(W * t)


def test_maxima_are_at_least_min_separation_apart_and_high_enough():
    t, w = damped()
    tp, vp = velocity_maxima(t, w)
    assert np.all(np.diff(tp) >= 0.75)
    assert np.all(vp >= 0.01)


def test_maxima_of_a_damped_oscillation_lie_on_its_exponential():
    lam = 0.2
    t, w = damped(lam)
    tp, vp = velocity_maxima(t, w)
    ratio = vp * np.exp(lam * tp / 2)
    assert np.ptp(ratio) / ratio.mean() < 1e-6


def test_refinement_recovers_the_true_peak_height():
    rate = 60.0
    t = np.arange(0.0, 20.0, 1.0 / rate)
    w = 0.1 * np.cos(W * (t - 0.0123))
    _, refined = velocity_maxima(t, w, refine=True)
    _, raw = velocity_maxima(t, w, refine=False)
    assert np.max(np.abs(refined - 0.1)) / 0.1 < 1e-6
    assert np.max(np.abs(raw - 0.1)) / 0.1 > 1e-5  # sampled heights are biased low


def test_refinement_moves_peak_times_by_at_most_half_a_sample():
    t, w = damped(rate=60.0)
    tp, _ = velocity_maxima(t, w, refine=True)
    tr, _ = velocity_maxima(t, w, refine=False)
    assert np.max(np.abs(tp - tr)) <= 0.5 / 60.0 + 1e-12


def test_envelope_goes_through_the_maxima():
    t, w = damped()
    env = envelope(t, w)
    # the spline passes through each maximum; on the grid, within one sample's change
    np.testing.assert_allclose(np.interp(env.peak_times, env.t, env.values), env.peak_values, rtol=1e-4)


def test_envelope_is_zero_outside_its_support_and_positive_inside():
    t, w = damped()
    env = envelope(t, w)
    assert np.all(env.values[env.t >= env.t_end] == 0.0)
    assert np.all(env.values[env.t < env.t_end] > 0.0)


def test_left_spline_rule_continues_the_first_cubic():
    t, w = damped()
    env = envelope(t, w, left="spline")
    # the exponential's Akima extrapolation back to t = 0 stays close to C e^{0}
    c = env.peak_values[0] * math.exp(0.1 * env.peak_times[0])
    assert env.values[0] == pytest.approx(c, rel=2e-3)
    assert env.values[0] > env.peak_values[0]


def test_left_hold_rule_keeps_the_first_maximum():
    t, w = damped()
    env = envelope(t, w, left="hold")
    assert env.values[0] == env.peak_values[0]


def test_left_linear_rule_uses_the_first_two_maxima():
    t, w = damped()
    env = envelope(t, w, left="linear")
    (t1, t2), (v1, v2) = env.peak_times[:2], env.peak_values[:2]
    assert env.values[0] == pytest.approx(v1 - (v2 - v1) / (t2 - t1) * t1, rel=1e-12)


def test_unknown_left_rule_is_an_error():
    t, w = damped()
    with pytest.raises(ValueError, match="left"):
        envelope(t, w, left="cubic")


def test_right_extension_continues_the_last_cubic_to_its_zero():
    from scipy.interpolate import Akima1DInterpolator

    t, w = ramp_velocity()
    env = envelope(t, w)
    assert env.right == "spline"
    spline = Akima1DInterpolator(env.peak_times, env.peak_values, extrapolate=True)
    assert abs(spline(env.t_end)) < 1e-12
    # the maxima of (1 - t/T)|cos| sit slightly before and below the line: zero near T
    assert env.t_end == pytest.approx(25.0, abs=0.1)


def test_right_extension_falls_back_to_the_line_when_the_last_cubic_turns_up():
    # maxima that flatten out at the end: the last cubic has a minimum above zero
    rate = 240.0
    t = np.arange(0.0, 12.0, 1.0 / rate)
    amp = np.interp(t, [0, 6, 9, 12], [1.0, 0.4, 0.33, 0.32])
    w = amp * np.cos(W * t)
    env = envelope(t, w)
    assert env.right == "linear"
    (ta, tb), (va, vb) = env.peak_times[-2:], env.peak_values[-2:]
    assert env.t_end == pytest.approx(tb - vb * (tb - ta) / (vb - va), rel=1e-12)


def test_grid_is_extended_when_the_record_ends_before_the_envelope_reaches_zero():
    t, w = ramp_velocity(duration=15.0, T=25.0)
    env = envelope(t, w)
    assert env.extended
    assert env.t[-1] >= env.t_end
    np.testing.assert_allclose(np.diff(env.t), 1 / 240.0, rtol=1e-9)
    np.testing.assert_array_equal(env.t[: t.size], t)
    assert env.on_record.size == t.size


def test_fewer_than_three_maxima_is_an_error_naming_the_counts():
    t = np.arange(0.0, 1.8, 1 / 240.0)
    w = 0.1 * np.cos(W * t)  # two maxima of |θ'| inside 1.8 s
    with pytest.raises(ValueError, match=r"found 1 maxima.*3 required.*432 samples"):
        envelope(t, w)


def test_quiet_record_is_an_error_naming_the_counts():
    t, w = damped(amp=0.001)
    with pytest.raises(ValueError, match=r"found 0 maxima.*3 required"):
        envelope(t, w)


def test_non_uniform_grid_is_an_error():
    t, w = damped()
    t = t.copy()
    t[100] += 1e-3
    with pytest.raises(ValueError, match="uniform"):
        envelope(t, w)


def test_min_height_excludes_small_maxima():
    t, w = damped(lam=0.2)
    tp_all, _ = velocity_maxima(t, w, min_height=0.01)
    tp_high, vp_high = velocity_maxima(t, w, min_height=0.1)
    assert 3 <= tp_high.size < tp_all.size
    assert np.all(vp_high >= 0.1)


def test_maxima_after_the_oscillation_has_ended_are_ignored():
    import numpy as np

    from tbexp.signal import envelope

    t = np.arange(0, 60, 1 / 240)
    om = np.where(t < 30, np.exp(-0.1 * t) * np.sin(2.8 * t), 0.0)
    om[int(50 * 240)] = 0.02  # a transient long after the motion stopped
    env = envelope(t, om)
    assert env.n_ignored == 1
    assert env.peak_times[-1] < 30 and env.t_end < 45


def test_gap_rule_can_be_switched_off():
    import numpy as np

    from tbexp.signal import envelope

    t = np.arange(0, 60, 1 / 240)
    om = np.where(t < 30, np.exp(-0.1 * t) * np.sin(2.8 * t), 0.0)
    om[int(50 * 240)] = 0.02
    env = envelope(t, om, max_gap=None)
    assert env.n_ignored == 0 and abs(env.peak_times[-1] - 50.0) < 0.01 and env.t_end > 50


def test_gap_rule_running_median_matches_numpy_median():
    from tbexp.signal.envelope import _first_gap

    rng = np.random.default_rng(3)
    for trial in range(200):
        gaps = rng.uniform(0.5, 1.5, size=int(rng.integers(2, 40)))
        if trial % 3 == 0:
            gaps[int(rng.integers(1, gaps.size))] *= rng.uniform(2.0, 8.0)
        expected = next((k for k in range(1, gaps.size) if gaps[k] > 4.0 * float(np.median(gaps[:k]))), None)
        assert _first_gap(gaps, 4.0) == expected


def test_akima_coefficients_are_scipys():
    from scipy.interpolate import Akima1DInterpolator

    from tbexp.signal.envelope import _akima

    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.3, 1.0, 40))
    y = np.exp(-0.05 * x) * (1 + 0.05 * rng.normal(size=40))
    y[10:13] = y[10]  # flat stretch: the Akima weights are undefined there
    ours, ref = _akima(x, y), Akima1DInterpolator(x, y, extrapolate=True)
    np.testing.assert_array_equal(ours.c, ref.c)
    s = np.linspace(x[0] - 2, x[-1] + 2, 1001)
    np.testing.assert_array_equal(ours(s), ref(s))


def test_quadratic_roots_agree_with_numpy():
    from tbexp.signal.envelope import _quadratic_roots

    rng = np.random.default_rng(4)
    for a, b, c in [*(rng.normal(size=3) * 10.0 ** rng.uniform(-3, 3, 3) for _ in range(500)),
                    (0.0, 2.0, 1.0), (1.0, 0.0, 0.0), (1.0, -2.0, 1.0), (1e-8, 1.0, -1.0)]:
        key = lambda z: (round(z.real, 9), z.imag)  # noqa: E731
        ours = sorted(_quadratic_roots(a, b, c), key=key)
        ref = sorted((complex(r) for r in np.roots([a, b, c])), key=key)
        assert len(ours) == len(ref)
        for p, q in zip(ours, ref, strict=True):
            assert abs(p - q) <= 1e-12 * (1 + abs(q))


def test_right_zero_of_the_last_cubic_agrees_with_the_companion_roots():
    from tbexp.signal.envelope import _decreasing_zero

    def reference(c, s):  # every real root from the companion matrix, then the rule
        real = lambda p: [r.real for r in map(complex, np.roots(p)) if abs(r.imag) <= 1e-9 * (1 + abs(r)) and r.real > s]  # noqa: E731
        zeros, turns = real(c), real(c[:3] * np.array([3.0, 2.0, 1.0]))
        if zeros and np.polyval(c[:3] * np.array([3.0, 2.0, 1.0]), s) < 0 and not any(u < min(zeros) for u in turns):
            return min(zeros)
        return None

    rng = np.random.default_rng(5)
    accepted = 0
    for _ in range(3000):
        c = rng.normal(size=4) * 10.0 ** rng.uniform(-3, 1, 4)
        s = rng.uniform(0.0, 2.0)
        c[3] += max(0.0, -np.polyval(c, s)) + abs(rng.normal())  # positive at s, like a maximum
        ref, ours = reference(c, s), _decreasing_zero(tuple(c), s)
        assert (ref is None) == (ours is None)
        if ref is not None:
            accepted += 1
            assert ours == pytest.approx(ref, rel=1e-9, abs=1e-12)
            assert abs(np.polyval(c, ours)) <= 1e-12 * np.abs(c).sum() * (1 + ours) ** 3
    assert accepted > 500
