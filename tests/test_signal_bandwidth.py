"""RMS bandwidth, eq. (2): closed forms, exactness for sampled envelopes, both methods."""

import math

import numpy as np
import pytest

from tbexp.signal import rms_bandwidth, rms_bandwidth_moments, storage_time, tb_product
from tbexp.signal.bandwidth import _forms_autocorrelation, _forms_fft, _forms_reference, _gram, _gram_by_quadrature

RAMP_BANDWIDTH_T = 2.0 * math.sqrt(56.0 / 11.0)  # Δω·T of the envelope 1 - t/T
RAMP_PRODUCT = 4.0 * math.sqrt(14.0 / 11.0) * (1.0 - math.exp(-0.5))


def exponential(lam, rate, decades=40.0):
    """e^{-λt/2} on [0, 2·decades/λ]: the truncation jump e^{-decades} is negligible."""
    t = np.arange(0.0, 2.0 * decades / lam, 1.0 / rate)
    return t, np.exp(-lam * t / 2.0)


def ramp(T, rate, tail=2.0):
    t = np.arange(0.0, T + tail, 1.0 / rate)
    return t, np.clip(1.0 - t / T, 0.0, None)


def test_ramp_closed_forms_are_the_spec_numbers():
    # Derived by hand: g(τ) = s²/2 - s³/6 with s = 1 - |τ|/T, ∫g'² / ∫g² = (2/15)/(33/1260) = 56/11.
    assert RAMP_BANDWIDTH_T == pytest.approx(4.51261, abs=1e-5)
    assert RAMP_PRODUCT == pytest.approx(1.77557, abs=1e-5)


@pytest.mark.parametrize("rate", [240.0, 60.0])
@pytest.mark.parametrize("lam", [0.05, 0.5])
def test_exponential_envelope_bandwidth_is_lambda(lam, rate):
    t, x = exponential(lam, rate)
    assert rms_bandwidth(x, 1.0 / rate) / lam - 1.0 == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("rate", [240.0, 60.0])
@pytest.mark.parametrize("lam", [0.05, 0.5])
def test_exponential_envelope_storage_time_is_one_over_lambda(lam, rate):
    t, x = exponential(lam, rate)
    assert storage_time(t, x) * lam - 1.0 == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("rate", [240.0, 60.0])
def test_exponential_envelope_product_is_one(rate):
    lam = 0.05
    t, x = exponential(lam, rate)
    prod = tb_product(storage_time(t, x), rms_bandwidth(x, 1.0 / rate))
    assert prod.raw == pytest.approx(1.0, abs=1e-4)
    assert prod.normalized == pytest.approx(1.0 / 1.75, abs=1e-4)


def test_exponential_envelope_is_exact_to_interpolation_error():
    # The only error left is the piecewise-linear interpolation: far below 1e-4 at 60 Hz.
    t, x = exponential(2.0, 60.0)
    assert abs(rms_bandwidth(x, 1.0 / 60.0) / 2.0 - 1.0) < 1e-7


def test_exponential_envelope_moments_match_closed_form():
    # g = e^{-a|τ|}/(2a): ∫g² = 1/(4a³), ∫g'² = 1/(4a) with a = λ/2.
    lam = 0.5
    a = lam / 2
    t, x = exponential(lam, 240.0)
    m0, m1 = rms_bandwidth_moments(x, 1.0 / 240.0)
    assert m0 == pytest.approx(1.0 / (4 * a**3), rel=1e-4)
    assert m1 == pytest.approx(1.0 / (4 * a), rel=1e-4)


@pytest.mark.parametrize("rate", [60.0, 240.0, 1000.0])
def test_ramp_envelope_bandwidth_matches_closed_form(rate):
    T = 20.0
    t, x = ramp(T, rate)
    assert rms_bandwidth(x, 1.0 / rate) * T / RAMP_BANDWIDTH_T - 1.0 == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("rate", [60.0, 240.0])
def test_ramp_envelope_ending_between_samples_matches_closed_form(rate):
    T = 7.0 + 0.37 / rate
    t, x = ramp(T, rate)
    assert rms_bandwidth(x, 1.0 / rate) * T / RAMP_BANDWIDTH_T - 1.0 == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("rate", [60.0, 240.0])
def test_ramp_envelope_storage_time_matches_closed_form(rate):
    T = 20.0
    t, x = ramp(T, rate)
    assert storage_time(t, x) == pytest.approx(T * (1.0 - math.exp(-0.5)), rel=1e-9)


@pytest.mark.parametrize("rate", [60.0, 240.0])
def test_ramp_envelope_product_is_1_77557(rate):
    T = 20.0
    t, x = ramp(T, rate)
    prod = tb_product(storage_time(t, x), rms_bandwidth(x, 1.0 / rate))
    assert prod.raw == pytest.approx(1.77557, abs=1e-3)
    assert prod.raw == pytest.approx(RAMP_PRODUCT, rel=1e-9)


def test_gaussian_envelope_bandwidth_is_one_over_sigma():
    # Smooth, no jumps: g ∝ exp(-τ²/4σ²), ∫g'²/∫g² = 1/(4σ²), Δω = 1/σ.
    sigma, rate = 1.5, 60.0
    t = np.arange(0.0, 30.0, 1.0 / rate)
    x = np.exp(-((t - 15.0) ** 2) / (2 * sigma**2))
    assert rms_bandwidth(x, 1.0 / rate) * sigma == pytest.approx(1.0, rel=1e-4)


def smooth_envelope(rate):
    """A fixed continuous envelope (jump at 0, smooth decay, zero at 40 s)."""
    t = np.arange(0.0, 45.0, 1.0 / rate)
    x = np.exp(-t / 10.0) * (1.0 - t / 40.0) * (1.0 + 0.2 * np.cos(0.3 * t))
    return np.clip(x, 0.0, None)


def test_bandwidth_is_independent_of_sampling_rate_and_padding():
    reference = rms_bandwidth(smooth_envelope(1000.0), 1e-3)
    for rate in (60.0, 240.0, 1000.0):
        x = smooth_envelope(rate)
        for factor in (2, 16):
            padded = np.concatenate([x, np.zeros((factor - 1) * x.size)])
            for method in ("fft", "autocorrelation"):
                value = rms_bandwidth(padded, 1.0 / rate, method=method)
                assert value / reference - 1.0 == pytest.approx(0.0, abs=1e-4), (rate, factor, method)
            assert rms_bandwidth(x, 1.0 / rate, method="fft", pad=factor) / reference - 1.0 == pytest.approx(0.0, abs=1e-4)


def test_bandwidth_is_exact_for_the_piecewise_linear_interpolant():
    # The same piecewise-linear function sampled on a 7× finer grid: identical Δω.
    rng = np.random.default_rng(1)
    x = 1.0 + rng.random(300)  # jumps at both ends, rough inside
    fine = np.interp(np.arange(0, 299 * 7 + 1) / 7.0, np.arange(300), x)
    assert rms_bandwidth(fine, 0.1 / 7.0) == pytest.approx(rms_bandwidth(x, 0.1), rel=1e-10)


def test_fft_and_autocorrelation_methods_agree():
    rng = np.random.default_rng(2)
    x = np.abs(rng.normal(size=5000)) + np.linspace(2.0, 0.0, 5000)
    a = rms_bandwidth(x, 1 / 240, method="autocorrelation")
    b = rms_bandwidth(x, 1 / 240, method="fft")
    assert b == pytest.approx(a, rel=1e-10)


@pytest.mark.parametrize("n", [2, 3, 10, 1001])
def test_fast_correlations_match_scipy_correlate(n):
    x = np.abs(np.random.default_rng(n).normal(size=n)) + 0.5
    ref = _forms_reference(x)
    np.testing.assert_allclose(_forms_autocorrelation(x), ref, rtol=1e-11)
    np.testing.assert_allclose(_forms_fft(x, 2), ref, rtol=1e-11)


def test_leading_and_trailing_zeros_do_not_change_a_ramp_from_zero():
    t = np.arange(0.0, 10.0, 0.01)
    x = np.interp(t, [0.0, 2.0, 8.0], [0.0, 1.0, 0.0])
    shifted = np.concatenate([np.zeros(123), x, np.zeros(77)])
    assert rms_bandwidth(shifted, 0.01) == pytest.approx(rms_bandwidth(x, 0.01), rel=1e-12)


def test_bandwidth_scales_inversely_with_time():
    x = smooth_envelope(240.0)
    assert rms_bandwidth(x, 2.0 / 240.0) == pytest.approx(0.5 * rms_bandwidth(x, 1.0 / 240.0), rel=1e-12)


def test_gram_tables_match_quadrature():
    for which in (0, 1):
        np.testing.assert_allclose(_gram(which), _gram_by_quadrature(which), atol=1e-15)


def test_zero_envelope_is_an_error():
    with pytest.raises(ValueError, match="zero"):
        rms_bandwidth(np.zeros(100), 0.01)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"method": "wavelet"}, "method"), ({"method": "fft", "pad": 1}, "pad")],
)
def test_bad_options_are_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rms_bandwidth(np.ones(10), 0.1, **kwargs)


def test_missing_dt_for_an_array_is_an_error():
    with pytest.raises(TypeError, match="dt"):
        rms_bandwidth(np.ones(10))


def test_tb_product_rejects_a_bad_normalization():
    with pytest.raises(ValueError, match="normalization"):
        tb_product(1.0, 1.0, normalization=0.0)


def test_tb_product_custom_normalization():
    prod = tb_product(2.0, 0.5, normalization=2.0)
    assert (prod.raw, prod.normalized, prod.normalization) == (1.0, 0.5, 2.0)


@pytest.mark.parametrize("n", [5, 64, 1001])
def test_spectral_method_matches_the_reference_forms(n):
    from tbexp.signal.bandwidth import _forms_spectral

    rng = np.random.default_rng(n)
    x = np.abs(rng.normal(size=n)) + 0.1
    np.testing.assert_allclose(_forms_spectral(x), _forms_reference(x), rtol=1e-11)


def test_spectral_method_is_the_default_and_agrees_with_autocorrelation():
    t, x = exponential(0.05, 240.0)
    a = rms_bandwidth(x, 1 / 240, method="autocorrelation")
    assert rms_bandwidth(x, 1 / 240) == pytest.approx(a, rel=1e-11)
    assert rms_bandwidth(x, 1 / 240, method="spectral") == rms_bandwidth(x, 1 / 240)
