"""θ' and θ'' from a sampled angle: gradient + 3rd-order zero-phase Butterworth at 10 Hz."""

import numpy as np
import pytest

import tbexp
from tbexp.signal import velocity_acceleration


@pytest.fixture(scope="module")
def record():
    return tbexp.simulate("case1", 6.0, duration=30.0, rate=240.0)


def interior(t):
    return (t > t[0] + 1.0) & (t < t[-1] - 1.0)


def test_filtered_velocity_of_a_noisy_angle_matches_the_exact_velocity(record):
    rng = np.random.default_rng(0)
    noisy = record.theta + rng.normal(scale=np.radians(0.005), size=record.t.size)
    omega, _ = velocity_acceleration(record.t, noisy)
    m = interior(record.t)
    rms = np.sqrt(np.mean((omega[m] - record.omega[m]) ** 2))
    assert rms / np.max(np.abs(record.omega)) <= 0.02


def test_velocity_of_a_clean_angle_is_accurate(record):
    omega, _ = velocity_acceleration(record.t, record.theta)
    m = interior(record.t)
    assert np.max(np.abs(omega[m] - record.omega[m])) / np.max(np.abs(record.omega)) < 1e-3


def test_acceleration_of_a_clean_angle_is_accurate(record):
    _, alpha = velocity_acceleration(record.t, record.theta)
    m = interior(record.t)
    # Coulomb friction makes θ'' jump by 2μ at each turning point; compare in rms
    rms = np.sqrt(np.mean((alpha[m] - record.alpha[m]) ** 2))
    assert rms / np.max(np.abs(record.alpha)) < 5e-3


def test_filter_has_zero_phase():
    t = np.arange(0.0, 20.0, 1 / 240)
    omega, _ = velocity_acceleration(t, np.sin(2 * np.pi * 2.0 * t))
    m = interior(t)
    expected = 2 * np.pi * 2.0 * np.cos(2 * np.pi * 2.0 * t)
    lag = np.argmax(np.correlate(omega[m], expected[m], "full")) - (m.sum() - 1)
    assert lag == 0


def test_cutoff_at_or_above_nyquist_is_an_error():
    t = np.arange(0.0, 10.0, 1 / 20)
    with pytest.raises(ValueError, match="Nyquist"):
        velocity_acceleration(t, np.sin(t), cutoff=10.0)


def test_non_uniform_grid_is_an_error():
    t = np.arange(0.0, 10.0, 1 / 240)
    t[50] += 1e-3
    with pytest.raises(ValueError, match="uniform"):
        velocity_acceleration(t, np.sin(t))


def test_too_short_record_is_an_error():
    t = np.arange(0.0, 0.05, 1 / 240)
    with pytest.raises(ValueError, match="too short"):
        velocity_acceleration(t, np.sin(t))


def test_noisy_angle_gives_no_end_transient_above_the_envelope_threshold():
    import numpy as np

    import tbexp
    from tbexp.signal import velocity_acceleration

    rec = tbexp.simulate("case1", 6.9)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(10):
        noisy = rec.theta + np.radians(0.005) * rng.standard_normal(rec.t.size)
        om, _ = velocity_acceleration(rec.t, noisy)
        worst = max(worst, np.abs(om[-240:] - rec.omega[-240:]).max())
    assert worst < 0.01  # the paper's 0.01 rad/s envelope threshold


@pytest.mark.parametrize("name", ["envelope", "velocity_acceleration", "wavelet_spectrum", "separate_harmonics",
                                  "instantaneous_decay_rate"])
def test_every_function_taking_t_rejects_a_non_uniform_grid(name):
    import tbexp.signal as sig

    t = np.arange(2000) / 240.0
    t[1000:] += 0.5 / 240.0  # a dropped half frame
    x = np.cos(2 * np.pi * 0.45 * t) * np.exp(-0.01 * t)
    fn = getattr(sig, name)
    with pytest.raises(ValueError, match="uniform increasing grid"):
        fn(t, np.abs(x) + 0.1 if name == "instantaneous_decay_rate" else x)
