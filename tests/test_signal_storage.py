"""Storage time: first fall of the squared envelope to 1/e of its maximum."""

import math

import numpy as np
import pytest

from tbexp.signal import envelope, storage_time


def test_linear_envelope_crossing_is_exact_between_samples():
    t = np.arange(0.0, 10.0, 0.5)  # coarse: the crossing is far from a sample
    x = np.clip(1.0 - t / 8.0, 0, None)
    assert storage_time(t, x) == pytest.approx(8.0 * (1 - math.exp(-0.5)), rel=1e-12)


def test_storage_time_is_measured_after_the_maximum():
    t = np.arange(0.0, 20.0, 0.01)
    x = np.where(t < 2.0, 0.5 + 0.25 * t, np.exp(-(t - 2.0)))  # rises to 1 at t = 2
    assert storage_time(t, x) == pytest.approx(2.5, abs=1e-4)


def test_storage_time_is_measured_from_the_first_sample():
    t = 5.0 + np.arange(0.0, 20.0, 0.01)
    x = np.exp(-(t - 5.0) / 2.0)
    assert storage_time(t, x) == pytest.approx(1.0, abs=1e-5)


def test_storage_time_accepts_an_envelope():
    t = np.arange(0.0, 60.0, 1 / 240)
    w = 0.1 * np.exp(-0.1 * t) * np.cos(2.8247 * t)
    env = envelope(t, w)
    assert storage_time(env) == pytest.approx(storage_time(env.t, env.values), rel=0)
    # (e^{-0.1t})² = 1/e at t = 5; the envelope's left extrapolation (first maximum at 1.1 s,
    # strong decay per swing) costs a few 1e-3 here
    assert storage_time(env) == pytest.approx(5.0, rel=1e-2)


def test_envelope_that_never_falls_to_one_over_e_is_an_error():
    t = np.arange(0.0, 1.0, 0.01)
    with pytest.raises(ValueError, match="never falls"):
        storage_time(t, 1.0 - 0.1 * t)


def test_zero_envelope_is_an_error():
    with pytest.raises(ValueError, match="zero"):
        storage_time(np.arange(5.0), np.zeros(5))


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError, match="shape"):
        storage_time(np.arange(5.0), np.ones(4))
