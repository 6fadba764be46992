"""Wavelet spectrum of θ' and the Morlet single-integral inverse."""

from __future__ import annotations

import numpy as np
import pytest
import pywt

import tbexp
from tbexp.signal.harmonics import fundamental_ridge, harmonic_ridge
from tbexp.signal.wavelet import inverse_wavelet, morlet_parameters, reconstruction_constant, wavelet_spectrum

FS = 240.0


@pytest.fixture(scope="module")
def case1():
    return tbexp.simulate("case1", 15.0, duration=60.0, rate=FS)


@pytest.fixture(scope="module")
def case2():
    return tbexp.simulate("case2", 11.2, duration=60.0, rate=FS)


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_morlet_parameters_and_frequency_axis():
    assert morlet_parameters("cmor10-1.0") == (10.0, 1.0)
    t = np.arange(2400) / FS
    s = wavelet_spectrum(t, np.cos(2 * np.pi * 1.0 * t), fmin=0.1, fmax=20.0, voices_per_octave=8)
    assert s.frequencies[0] == pytest.approx(0.1) and s.frequencies[-1] == pytest.approx(20.0)
    assert np.allclose(np.diff(np.log(s.frequencies)), s.log_step)
    # the scale <-> frequency mapping is pywt's own
    w = pywt.ContinuousWavelet("cmor1.5-1.0")
    assert np.allclose(pywt.scale2frequency(w, s.scales) / s.dt, s.frequencies, rtol=1e-12)
    assert s.magnitude.max() == pytest.approx(1.0)
    assert s.magnitude_db().max() == pytest.approx(0.0)
    assert s.magnitude_db(floor=-80.0).min() >= -80.0


@pytest.mark.parametrize("engine", ["fft", "pywt"])
def test_tone_amplitude_is_its_amplitude(engine):
    """The amplitude scalogram 2|W|/√a of A cos(2π f t) peaks at f with value A."""
    t = np.arange(int(40 * FS)) / FS
    s = wavelet_spectrum(t, 0.3 * np.cos(2 * np.pi * 2.0 * t), fmin=0.5, fmax=8.0, engine=engine)
    mid = s.amplitude[:, 4000:6000]
    j = int(np.argmax(mid.mean(axis=1)))
    assert s.frequencies[j] == pytest.approx(2.0, rel=0.03)
    # the scale grid does not land exactly on 2 Hz: compare with Ψ at that offset
    B, C = s.bandwidth, s.center
    expect = 0.3 * np.exp(-np.pi**2 * B * (C * 2.0 / s.frequencies[j] - C) ** 2)
    assert mid[j].mean() == pytest.approx(expect, rel=2e-3)


def test_reconstruction_constant_matches_grid_sum():
    B, C = 1.5, 1.0
    u = np.linspace(-12, 3, 300001)
    grid = np.sum(np.exp(-np.pi**2 * B * (np.exp(u) - C) ** 2)) * (u[1] - u[0])
    assert reconstruction_constant(B, C) == pytest.approx(grid, rel=1e-5)


def test_fft_engine_matches_pywt_on_case1(case1):
    a = wavelet_spectrum(case1.t, case1.omega, engine="fft")
    b = wavelet_spectrum(case1.t, case1.omega, engine="pywt")
    # pywt's kernel is box-averaged over a sample and half-sample shifted at odd
    # kernel lengths: at most 5.5e-4 of the maximum here (at 20 Hz, the record's end)
    assert np.abs(a.magnitude - b.magnitude).max() < 1e-3
    assert _rel(inverse_wavelet(a), inverse_wavelet(b)) < 1e-3


def test_reconstruction_case1(case1):
    """All scales reproduce θ' (Case 1, 15°): 1.93 % with the default 0.05–20 Hz axis
    (the loss is the very-low band below ~0.09 Hz: θ''s net drift over the record),
    0.73 % with the separation axis 0.01–115 Hz."""
    s = wavelet_spectrum(case1.t, case1.omega)
    assert _rel(inverse_wavelet(s), case1.omega) <= 0.02
    wide = wavelet_spectrum(case1.t, case1.omega, fmin=0.01, fmax=115.0)
    assert _rel(inverse_wavelet(wide), case1.omega) <= 0.008


def test_reconstruction_case2(case2):
    """Case 2, 11.2°: impacts make θ' jump, whose content reaches the Nyquist frequency.
    0.01–115 Hz: 3.9 %; the 0.05–20 Hz display axis loses 13 % (above 20 Hz: half of it)."""
    wide = wavelet_spectrum(case2.t, case2.omega, fmin=0.01, fmax=115.0)
    assert _rel(inverse_wavelet(wide), case2.omega) <= 0.05
    narrow = wavelet_spectrum(case2.t, case2.omega)
    assert 0.10 < _rel(inverse_wavelet(narrow), case2.omega) < 0.15  # documented limit


def test_impact_bursts_localised(case2):
    """Scalogram energy above 3 Hz within ±0.2 s of each impact ≥ 20× its level
    elsewhere (low-Q wavelet cmor0.5-1.0, Case 2 at 11.2°).

    Measured: all windows together vs everywhere else while the pendulum moves: 286×;
    each impact vs the rest of its own ±1 s neighbourhood: 166, 210, 213, 173, 84×;
    each impact vs the global elsewhere level: 949, 329, 110, 34 and 7.9× — the 5th
    impact's velocity jump (0.078 rad/s) is 11× smaller than the first's (0.87 rad/s),
    its burst 125× weaker, so against a record-wide level only the first four pass.
    """
    s = wavelet_spectrum(case2.t, case2.omega, wavelet="cmor0.5-1.0", fmin=0.05, fmax=20.0)
    energy = (s.amplitude[s.frequencies > 3.0] ** 2).sum(axis=0)
    times = np.array([e.time for e in case2.impacts])
    assert times.size == 5
    near = np.zeros(s.t.size, dtype=bool)
    for ti in times:
        near |= np.abs(s.t - ti) <= 0.2
    moving = s.t <= times[-1] + 5.0
    elsewhere = energy[moving & ~near].mean()
    assert energy[near].mean() >= 20.0 * elsewhere
    for k, ti in enumerate(times):
        win = energy[np.abs(s.t - ti) <= 0.2].mean()
        local = energy[(np.abs(s.t - ti) <= 1.0) & ~near].mean()
        assert win >= 20.0 * local, ti
        if k < 4:
            assert win >= 20.0 * elsewhere, ti


def test_case1_third_harmonic_ridge(case1):
    """High-Q wavelet: Case 1's weak 3rd (and 5th) harmonics are visible; the 3rd
    harmonic's ridge lies within 2 % of 3 × the fundamental."""
    s = wavelet_spectrum(case1.t, case1.omega, wavelet="cmor10-1.0", fmin=0.2, fmax=4.0)
    f1 = fundamental_ridge(s)
    r3 = harmonic_ridge(s, f1, 3)
    r5 = harmonic_ridge(s, f1, 5)
    core = (s.t > 12) & (s.t < 48)
    ratio = r3.frequency[core] / (3 * f1.frequency[core])
    assert np.all(np.abs(ratio - 1) < 0.02)
    assert np.median(np.abs(r5.frequency[core] / (5 * f1.frequency[core]) - 1)) < 0.02
    # levels relative to the fundamental (paper: −66 and −76 dB)
    l3 = 20 * np.log10(np.median(r3.amplitude[core] / f1.amplitude[core]))
    l5 = 20 * np.log10(np.median(r5.amplitude[core] / f1.amplitude[core]))
    assert -75 < l3 < -60 and l5 < l3
