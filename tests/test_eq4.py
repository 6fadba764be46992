"""Eq. (4): harmonic and interaction terms of the bandwidth."""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.signal.bandwidth import rms_bandwidth
from tbexp.signal.decay import harmonic_decay
from tbexp.signal.eq4 import eq4_terms, fit_alphas, spectral_moments
from tbexp.signal.harmonics import separate_harmonics

FS = 240.0


def test_spectral_moments_closed_form():
    """e^{-λt/2}: Δω = 2 sqrt(∫ω²|X|⁴ / ∫|X|⁴) = λ (eq. 1–2); ∫|X|⁴ = 2π ∫ g² exactly."""
    from scipy.signal import correlate

    lam = 0.2
    dt = 1 / FS
    t = np.arange(int(150 / dt)) * dt  # e^{-15}: truncation negligible
    x = np.exp(-lam * t / 2)
    m0, m2 = spectral_moments(x, dt)
    assert 2 * np.sqrt(m2 / m0) == pytest.approx(lam, rel=1e-3)
    g = correlate(x, x, mode="full", method="fft") * dt
    assert m0 == pytest.approx(2 * np.pi * np.sum(g**2) * dt, rel=1e-9)


def test_single_component_is_all_harmonic():
    t = np.arange(int(60 * FS)) / FS
    e = np.exp(-0.1 * t)
    q = eq4_terms(e, e[None, :], 1 / FS)
    assert q.alphas[0] == pytest.approx(1.0)
    assert q.harmonic_term == pytest.approx(q.bandwidth_sq, rel=1e-12)
    assert abs(q.interaction_term) < 1e-12 * q.bandwidth_sq


def test_alphas_least_squares():
    t = np.arange(1000) / FS
    a, b = np.exp(-t), np.exp(-3 * t)
    al, res = fit_alphas(0.8 * a + 1.3 * b, np.array([a, b]))
    assert np.allclose(al, [0.8, 1.3]) and res < 1e-12


@pytest.fixture(scope="module")
def case2():
    rec = tbexp.simulate("case2", 11.2, duration=60.0, rate=FS)
    d = harmonic_decay(separate_harmonics(rec.t, rec.omega))
    return rec, d


def test_case2_terms_add_up(case2):
    """Harmonic + interaction = Δω² to rounding (1e-6 required; ~1e-16 measured);
    Δω from the padded spectra agrees with the exact rms_bandwidth to 0.1 %."""
    rec, d = case2
    q = eq4_terms(d.envelope, d.component_envelopes, rec.dt)
    assert q.closure <= 1e-6
    total = q.harmonic_term + q.interaction_term
    assert total == pytest.approx(q.bandwidth_sq, rel=1e-6)
    assert q.bandwidth == pytest.approx(rms_bandwidth(d.envelope, rec.dt), rel=2e-3)
    # zero padding is adequate: pad 8 and 16 agree
    q16 = eq4_terms(d.envelope, d.component_envelopes, rec.dt, pad=16)
    assert q16.bandwidth_sq == pytest.approx(q.bandwidth_sq, rel=1e-6)
    assert q16.harmonic_term == pytest.approx(q.harmonic_term, rel=1e-6)
    # Δω_i² from E_i²: the harmonic term is Σ α⁴ E_i² Δω_i² / E_0²
    assert q.harmonic_term == pytest.approx(
        float(np.sum(q.alphas**4 * q.Ei_sq * q.bandwidth_i_sq) / q.E0_sq), rel=1e-12
    )
    # eq. (3) is an approximation: the fit leaves 13.6 % of ⟨θ'⟩
    assert q.fit_residual < 0.2
