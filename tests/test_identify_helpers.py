"""The general fitting helpers the identification uses (tbexp.signal._fitting), against known signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tbexp.signal import lowpass, noise_level, spectral_peak, turning_points

RATE = 240.0


def test_noise_level_recovers_white_noise_on_a_smooth_swing():
    t = np.arange(int(60 * RATE)) / RATE
    sigma = math.radians(0.005)
    y = 0.1 * np.cos(2.8247 * t) + np.random.default_rng(1).normal(0.0, sigma, t.size)
    assert noise_level(y) == pytest.approx(sigma, rel=0.03)


def test_turning_points_of_a_cosine_are_its_extrema():
    t = np.arange(int(10 * RATE)) / RATE
    w = 2.8247
    times, values = turning_points(t, 0.1 * np.cos(w * t), min_prominence=1e-3)
    k = np.arange(1, times.size + 1)
    np.testing.assert_allclose(times, k * math.pi / w, atol=1e-4)
    np.testing.assert_allclose(values, 0.1 * (-1.0) ** k, rtol=1e-3)


def test_spectral_peak_is_sub_bin_accurate():
    t = np.arange(int(40 * RATE)) / RATE  # a 0.025 Hz bin before padding
    assert spectral_peak(t, np.cos(2.8247 * t + 0.3)) == pytest.approx(2.8247, rel=2e-4)


def test_lowpass_keeps_the_band_and_removes_the_rest():
    t = np.arange(int(20 * RATE)) / RATE
    slow, fast = np.sin(2 * math.pi * 0.45 * t), np.sin(2 * math.pi * 40.0 * t)
    y = lowpass(slow + fast, 1.0 / RATE, cutoff=10.0, order=3)
    inner = slice(int(RATE), -int(RATE))
    assert np.max(np.abs(y[inner] - slow[inner])) < 1e-3
