"""Fundamental ridge and harmonic separation by inverse wavelet transform."""

from __future__ import annotations

import math

import numpy as np
import pytest

import tbexp
from tbexp.signal.harmonics import fundamental_ridge, harmonic_masks, separate_harmonics
from tbexp.signal.wavelet import inverse_wavelet, wavelet_spectrum

FS = 240.0


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def two_tone():
    """A1(t) cos φ(t) + A2(t) cos(2φ(t) + ψ): decaying amplitudes, slow chirp 0.5 → 0.46 Hz."""
    t = np.arange(int(60 * FS) + 1) / FS
    phi = 2 * np.pi * (0.5 * t - 0.04 * t**2 / 120.0)
    c1 = 0.6 * np.exp(-t / 30.0) * np.cos(phi)
    c2 = 0.2 * np.exp(-t / 12.0) * np.cos(2 * phi + 0.7)
    return t, c1, c2, separate_harmonics(t, c1 + c2)


@pytest.fixture(scope="module")
def sep_case2():
    rec = tbexp.simulate("case2", 11.2, duration=60.0, rate=FS)
    return rec, separate_harmonics(rec.t, rec.omega)


def test_two_component_recovery(two_tone):
    """Each component within 5 % (relative L2) away from the edges (8–52 s).
    Measured: 0.30 % and 1.5 % (cmor8-1.0)."""
    t, c1, c2, h = two_tone
    core = (t > 8) & (t < 52)
    assert _rel(h.component(1)[core], c1[core]) <= 0.05
    assert _rel(h.component(2)[core], c2[core]) <= 0.05
    # the instantaneous amplitude follows A1(t)
    a1 = 0.6 * np.exp(-t / 30.0)
    assert _rel(h.amplitudes[0][core], a1[core]) < 0.01
    # the ridge follows the chirp 0.5 − 0.04 t / 60 Hz
    f_true = 0.5 - 0.04 * t / 60.0
    assert np.max(np.abs(h.ridge.frequency[core] / f_true[core] - 1)) < 0.01


def test_components_plus_residual_is_reconstruction(two_tone, sep_case2):
    for h in (two_tone[3], sep_case2[1]):
        total = h.components.sum(axis=0) + h.residual
        scale = np.abs(h.reconstruction).max()
        assert np.abs(total - h.reconstruction).max() <= 1e-10 * scale
        # the residual is the inverse of the unlabelled cells, computed independently
        direct = inverse_wavelet(h.spectrum, h.labels == 0)
        assert np.abs(direct - h.residual).max() <= 1e-10 * scale
        # and each component that of its own cells
        direct2 = inverse_wavelet(h.spectrum, h.labels == 2)
        assert np.abs(direct2 - h.component(2)).max() <= 1e-10 * scale


def test_masks_partition_and_follow_ridge():
    f = np.geomspace(0.1, 10, 200)
    f1 = np.array([0.45, 0.5, 0.6])
    lab = harmonic_masks(f, f1, 3)
    for k, ff in enumerate(f1):
        r = f / ff
        assert np.all(lab[(r > 0.75) & (r < 1.35), k] == 1)
        assert np.all(lab[(r > 1.5) & (r < 2.4), k] == 2)
        assert np.all(lab[(r > 2.5) & (r < 3.4), k] == 3)
        assert np.all(lab[(r < 0.7) | (r > 3.5), k] == 0)


def test_case2_reconstruction_and_hardening(sep_case2):
    """Case 2, 11.2°: all scales reproduce θ' to 3.9 % (limit: the velocity jumps'
    content above 115 Hz and below 0.01 Hz); the fundamental's frequency falls as
    energy falls (hardening): above 0.6 Hz in the first 5 s, the free ω_d/2π once the impacts stop."""
    rec, h = sep_case2
    assert h.reconstruction_error <= 0.10
    assert h.reconstruction_error <= 0.045
    f = h.ridge.frequency
    early = f[(h.t > 1) & (h.t < 5)].mean()
    late = f[(h.t > 12) & (h.t < 25)].mean()
    f_free = math.sqrt(2.8247**2 - (0.0056 / 2) ** 2) / (2 * math.pi)  # no impacts after 6.6 s
    assert early > 0.6 and late == pytest.approx(f_free, rel=0.01) and early > 1.15 * late
    # the 2nd harmonic dies early (paper: within ~5 s): its amplitude is 10 % of its
    # start at 6–7 s, < 5 % after 8 s (cmor8 smears by ~2 s), while the fundamental
    # still has 18 % at 8–10 s and lasts until the pendulum sticks (27.5 s)
    a1, a2 = h.amplitudes
    start = (h.t > 0.5) & (h.t < 2)
    assert a2[(h.t > 8) & (h.t < 25)].max() < 0.05 * a2[start].max()
    assert a1[(h.t > 8) & (h.t < 10)].max() > 0.15 * a1[start].max()
    assert a1[(h.t > 24) & (h.t < 26)].max() > 0.01 * a1[start].max()


def test_case3_softening():
    """Case 3 (8.6°): after the impacts stop the frequency rises as energy falls."""
    rec = tbexp.simulate("case3", 8.6, duration=60.0, rate=FS)
    s = wavelet_spectrum(rec.t, rec.omega, fmin=0.2, fmax=3.0)
    f = fundamental_ridge(s).frequency
    at = lambda a, b: f[(s.t > a) & (s.t < b)].mean()  # noqa: E731
    assert at(8, 12) < at(14, 18) < at(22, 30)
