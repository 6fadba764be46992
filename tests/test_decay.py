"""Instantaneous decay rates of the harmonics (Ext. Data Figs. 2 and 4)."""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.signal.decay import energy_share, harmonic_decay, instantaneous_decay_rate, mean_decay_rate
from tbexp.signal.harmonics import separate_harmonics

FS = 240.0


def test_exponential_envelope_rate_is_lambda():
    lam = 0.3
    t = np.arange(int(40 * FS)) / FS
    e = np.exp(-lam * t / 2)
    for smoothing in (0.0, 1.0, 3.0):
        g = instantaneous_decay_rate(t, e, smoothing=smoothing)
        assert np.nanmax(np.abs(g - lam)) < 1e-9
    assert mean_decay_rate(t, e, 1.0 / lam) == pytest.approx(lam, rel=1e-9)
    assert mean_decay_rate(t, e, 1.0 / lam, t_end=20.0) == pytest.approx(lam, rel=1e-9)


def test_growth_gives_negative_rate_and_linear_decay_closed_form():
    t = np.arange(int(20 * FS)) / FS
    grow = np.exp(0.1 * t)  # energy grows at 0.2 1/s
    assert np.nanmedian(instantaneous_decay_rate(t, grow)) == pytest.approx(-0.2, rel=1e-6)
    T = 30.0
    lin = np.clip(1 - t / T, 0, None)
    g = instantaneous_decay_rate(t, lin, smoothing=0.0)
    mid = (t > 2) & (t < 18)
    assert np.allclose(g[mid], 2.0 / (T - t[mid]), rtol=1e-4)
    # mean after Δt = T(1 − e^{-1/2}) up to e² = 1e-2: ln(e^{-1} / 1e-2) / (0.9 T − Δt)
    t2 = np.arange(int(40 * FS)) / FS
    lin2 = np.clip(1 - t2 / T, 0, None)
    dt_store = T * (1 - np.exp(-0.5))
    expect = np.log(np.exp(-1) / 1e-2) / (0.9 * T - dt_store)
    assert mean_decay_rate(t2, lin2, dt_store) == pytest.approx(expect, rel=1e-4)


def test_energy_share_sums_to_one():
    e = np.array([[1.0, 0.5, 0.0], [0.0, 0.5, 0.0]])
    s = energy_share(e)
    assert np.allclose(s[:, :2].sum(axis=0), 1.0) and np.isnan(s[:, 2]).all()
    assert s[0, 1] == pytest.approx(0.5)


@pytest.fixture(scope="module")
def decay_case2():
    rec = tbexp.simulate("case2", 11.2, duration=60.0, rate=FS)
    return harmonic_decay(separate_harmonics(rec.t, rec.omega))


@pytest.fixture(scope="module")
def decay_case3():
    rec = tbexp.simulate("case3", 8.6, duration=60.0, rate=FS)
    return harmonic_decay(separate_harmonics(rec.t, rec.omega))


def test_case2_decay_rates(decay_case2):
    """Case 2, 11.2°: Δt = 1.25 s, mean decay rate after Δt 0.451 1/s (up to the
    energy's 1 % level at 9.26 s); the 2nd harmonic decays much faster than the fundamental."""
    d = decay_case2
    assert d.storage_time == pytest.approx(1.254, abs=0.01)
    assert d.mean_rate == pytest.approx(0.451, abs=0.005)
    assert d.mean_rate > 1.0 / d.storage_time * 0.5
    g2 = d.component_rates[1]
    # the 2nd harmonic (and higher) decay disproportionally fast (paper appendix A1)
    assert not d.component_mean_rates[1] < 1.5 * d.component_mean_rates[0]  # NaN: no envelope left
    early = (d.t > 2) & (d.t < 4)
    # the 2nd harmonic decays faster than the fundamental over the impacts
    assert np.nanmean(g2[early]) > np.nanmean(d.component_rates[0][early])
    assert np.allclose(np.nansum(d.share, axis=0)[d.envelope > 0.05 * d.envelope.max()], 1.0)


def test_case3_second_harmonic_gains_energy(decay_case3):
    """Case 3: the 2nd harmonic's decay rate goes negative (it gains energy) — not clipped."""
    d = decay_case3
    g2 = d.component_rates[1]
    assert np.nanmin(g2) < -0.1
    assert np.nanmin(d.component_rates[0][(d.t > 3) & (d.t < 30)]) > -0.1
