"""Complex-Morlet wavelet spectrum of θ' and its single-integral inverse.

The wavelet is PyWavelets' complex Morlet ``cmorB-C``,

    ψ(u) = (π B)^(-1/2) exp(-u²/B) exp(i 2π C u),   Ψ(ξ) = exp(-π² B (ξ - C)²),

with B the bandwidth and C the centre frequency (cycles per unit scale). A high-Q
wavelet (``cmor10-1.0``) separates Case 1's weak 3rd and 5th harmonics from the
fundamental; a low-Q one (``cmor1-1.0``) localises impact bursts in time.

PyWavelets' ``cwt`` is the engine (``method="fft"``); its coefficients follow the
L2 convention with the scale ``a`` in samples,

    W(a, b) = a^(-1/2) Σ_n x[n] ψ*((n - b)/a),

so that a tone A cos(2π f t) at the centre frequency of scale a gives |W| = A √a / 2.
The *amplitude* scalogram 2|W|/√a (the L1 convention of most wavelet toolboxes, and
of the paper's −66/−76 dB harmonic levels) shows a tone's amplitude directly.

Two engines compute the same transform:

- ``engine="pywt"``: ``pywt.cwt(..., method="fft")`` at the full rate, with
  ``precision`` raised so that the largest scale is resolved (pywt's default
  ``precision=12`` samples the wavelet on 4096 points: beyond a scale of 256 samples,
  i.e. below 0.94 Hz at 240 Hz, the kernel becomes a comb — its "zipper" effect).
  pywt's kernel is also box-averaged over one sample (a sinc(f dt) loss, 1 % at 20 Hz
  and 240 Hz) and, at the scales where its length is odd, shifted by half a sample.
- ``engine="fft"`` (default): the same wavelet and normalisation evaluated exactly in
  the frequency domain, only on the bins where Ψ(aν) is non-negligible — the natural
  "decimation" of the low-frequency scales. 2–5× faster than pywt and free of the
  discretisation artefacts above; ``benchmarks/bench_wavelet.py`` measures both and
  their difference.

References
----------
Mojahed, Tsakmakidis, Bergman, Vakakis, *Exceeding the classical time-bandwidth
product in nonlinear time-invariant systems*, Fig. 3 and appendix A1.
A. Mojahed, L. A. Bergman, A. F. Vakakis (2021), New inverse wavelet transform method
with broad application in dynamics, Mech. Syst. Signal Process. 156, 107691.
J. Morlet et al. (1982), single-integral inverse of the continuous wavelet transform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pywt

from ._grid import check_grid
from ._lazy import scipy_fft as sfft

__all__ = [
    "WaveletSpectrum",
    "morlet_parameters",
    "wavelet_spectrum",
    "reconstruction_constant",
    "inverse_wavelet",
]


@dataclass(frozen=True, eq=False)
class WaveletSpectrum:
    """Complex-Morlet CWT of a uniformly sampled signal (Fig. 3 wavelet spectra).

    Attributes
    ----------
    t : numpy.ndarray
        Time axis (s), the input grid.
    frequencies : numpy.ndarray
        Frequency of every scale (Hz), ascending, log spaced.
    scales : numpy.ndarray
        Scales in samples of the full-rate grid (``C / (f dt)``), descending.
    coefficients : numpy.ndarray
        Complex CWT coefficients, shape ``(len(frequencies), len(t))``, pywt's L2
        convention (see module docstring).
    amplitude : numpy.ndarray
        ``2 |W| / √a``: the local amplitude of a tone (signal units, rad/s for θ').
    magnitude : numpy.ndarray
        ``amplitude / amplitude.max()``, in (0, 1] — the paper's normalised wavelet
        transform magnitude.
    wavelet : str
        The pywt name, ``"cmorB-C"``.
    bandwidth, center : float
        B and C of the wavelet.
    dt : float
        Sampling interval (s).
    log_step : float
        Spacing of the frequency axis in ln f (the quadrature weight of the inverse).
    engine : str
        ``"fft"`` or ``"pywt"`` (see :func:`wavelet_spectrum`).
    """

    t: np.ndarray
    frequencies: np.ndarray
    scales: np.ndarray
    coefficients: np.ndarray
    amplitude: np.ndarray
    magnitude: np.ndarray
    wavelet: str
    bandwidth: float
    center: float
    dt: float
    log_step: float
    engine: str

    def magnitude_db(self, floor: float = -120.0) -> np.ndarray:
        """Normalised magnitude in dB (20 log10), clipped below at ``floor``."""
        with np.errstate(divide="ignore"):
            db = 20.0 * np.log10(self.magnitude)
        return np.maximum(db, floor)

    def cone_of_influence(self) -> np.ndarray:
        """Edge-affected region: ``True`` where a scale's e-folding time √(B/2)·a·dt
        reaches past either end of the record (same shape as ``coefficients``)."""
        half = math.sqrt(self.bandwidth / 2.0) * self.scales * self.dt
        t0, t1 = self.t[0], self.t[-1]
        return (self.t[None, :] - t0 < half[:, None]) | (t1 - self.t[None, :] < half[:, None])


def morlet_parameters(wavelet: str) -> tuple[float, float]:
    """Bandwidth B and centre frequency C of a pywt complex Morlet ``cmorB-C``.

    Parameters
    ----------
    wavelet : str
        A pywt name such as ``"cmor1.5-1.0"``.

    Returns
    -------
    (B, C):
        Floats.

    Examples
    --------
    >>> morlet_parameters("cmor1.5-1.0")
    (1.5, 1.0)
    """
    w = pywt.ContinuousWavelet(wavelet)
    if w.family_name != "Complex Morlet wavelets" and not wavelet.startswith("cmor"):
        raise ValueError(f"{wavelet!r} is not a complex Morlet wavelet (cmorB-C)")
    return float(w.bandwidth_frequency), float(w.center_frequency)


def _precision_for(scale_max: float, span: float = 16.0) -> int:
    """pywt ``precision`` so the wavelet is sampled finer than one signal sample."""
    return max(12, int(math.ceil(math.log2(span * scale_max * 1.25 + 1))))


def _analytic_cwt(x: np.ndarray, scales: np.ndarray, B: float, C: float) -> np.ndarray:
    """pywt's cmorB-C CWT evaluated exactly in the frequency domain.

    W(a, ·) = IFFT[ X(ν) √a Ψ(a ν) ] with Ψ(ξ) = exp(-π² B (ξ - C)²) (real), ν in
    cycles per sample; the signal is zero padded beyond the longest wavelet
    (6 e-folding times) so the circular convolution equals pywt's linear one.
    Only the bins where Ψ exceeds 1e-16 are filled.
    """
    n = x.size
    out = np.empty((scales.size, n), dtype=complex)
    half = math.sqrt(-math.log(1e-16) / (math.pi**2 * B))  # |aν - C| beyond which Ψ < 1e-16
    # Zero padding per scale: the kernel's envelope exp(-(k/a)²/B) is below 1e-5 of its
    # peak beyond 5 standard deviations; scales are grouped by the power-of-two FFT
    # length that holds the record plus that reach (short FFTs for the short kernels).
    reach = 5.0 * math.sqrt(B / 2.0) * scales
    lengths = 2 ** np.ceil(np.log2(n + reach + 1)).astype(int)
    for L in np.unique(lengths):
        L = int(L)
        X = sfft().fft(x, L, workers=1)
        nu = sfft().fftfreq(L)
        buf = np.zeros(L, dtype=complex)
        for k in np.nonzero(lengths == L)[0]:
            a = float(scales[k])
            lo, hi = (C - half) / a, (C + half) / a
            i0 = max(0, int(math.floor(lo * L)))
            i1 = min(L // 2, int(math.ceil(hi * L)) + 1)
            buf[:] = 0.0
            if lo < 0:  # the wavelet's (tiny) negative-frequency part
                j0 = max(L // 2, L + int(math.floor(lo * L)))
                buf[j0:] = X[j0:] * (math.sqrt(a) * np.exp(-(math.pi**2) * B * (a * nu[j0:] - C) ** 2))
            sl = slice(i0, i1)
            buf[sl] = X[sl] * (math.sqrt(a) * np.exp(-(math.pi**2) * B * (a * nu[sl] - C) ** 2))
            out[k] = sfft().ifft(buf, workers=1)[:n]
    return out


def wavelet_spectrum(
    t: np.ndarray,
    x: np.ndarray,
    *,
    wavelet: str = "cmor1.5-1.0",
    fmin: float = 0.05,
    fmax: float = 20.0,
    voices_per_octave: int = 16,
    engine: str = "fft",
) -> WaveletSpectrum:
    """Complex-Morlet CWT of θ' on a log-spaced frequency axis (Fig. 3).

    Parameters
    ----------
    t : numpy.ndarray
        Uniform time grid (s).
    x : numpy.ndarray
        The signal, normally the angular velocity θ' (rad/s).
    wavelet : str
        pywt complex Morlet name ``"cmorB-C"``; high Q (e.g. ``"cmor10-1.0"``) for
        weak harmonics, low Q (``"cmor1-1.0"``) for impact localisation.
    fmin, fmax : float
        Frequency range (Hz), 0 < fmin < fmax < Nyquist.
    voices_per_octave : int
        Scales per octave. The inverse needs a step in ln f well below the wavelet's
        relative bandwidth 1/(π C √(2B)); 16 is ample for B ≥ 1.
    engine : str
        ``"fft"`` (default): the same wavelet and normalisation as pywt, evaluated
        exactly in the frequency domain (band-limited, one inverse FFT per scale);
        ``"pywt"``: ``pywt.cwt(..., method="fft")`` with ``precision`` raised so the
        largest scale is resolved (the reference; slower, and its kernel is shifted
        by up to half a sample at some scales and box-averaged over one sample —
        see ``tests/test_wavelet.py`` for the measured agreement).

    Returns
    -------
    WaveletSpectrum

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 20.0, 1 / 60)
    >>> ws = wavelet_spectrum(t, np.cos(2 * np.pi * 0.5 * t), fmin=0.2, fmax=2.0)
    >>> f_peak = ws.frequencies[np.argmax(ws.magnitude[:, t.size // 2])]
    >>> bool(abs(f_peak - 0.5) < 0.02)
    True

    References
    ----------
    Paper Fig. 3 (normalised wavelet transform magnitude); PyWavelets ``cwt``,
    ``scale2frequency``.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or x.shape != t.shape:
        raise ValueError("t and x must be 1-D arrays of the same length")
    dt = check_grid(t)
    fs = 1.0 / dt
    if not (0 < fmin < fmax < fs / 2):
        raise ValueError(f"need 0 < fmin < fmax < Nyquist ({fs / 2:g} Hz)")
    B, C = morlet_parameters(wavelet)
    n_oct = math.log2(fmax / fmin)
    n_f = max(2, int(round(n_oct * voices_per_octave)) + 1)
    frequencies = np.geomspace(fmin, fmax, n_f)
    log_step = float(np.log(frequencies[1] / frequencies[0]))
    scales = C / (frequencies * dt)  # samples; f = scale2frequency(w, a) / dt
    if engine == "pywt":
        w = pywt.ContinuousWavelet(wavelet)
        prec = _precision_for(scales.max())
        coefs, _ = pywt.cwt(x, scales, w, sampling_period=dt, method="fft", precision=prec)
        coefs = np.asarray(coefs, dtype=complex)
    elif engine == "fft":
        coefs = _analytic_cwt(x, scales, B, C)
    else:
        raise ValueError("engine must be 'fft' or 'pywt'")
    amplitude = 2.0 * np.abs(coefs) / np.sqrt(scales)[:, None]
    peak = amplitude.max()
    magnitude = amplitude / peak if peak > 0 else amplitude
    return WaveletSpectrum(
        t=t,
        frequencies=frequencies,
        scales=scales,
        coefficients=coefs,
        amplitude=amplitude,
        magnitude=magnitude,
        wavelet=wavelet,
        bandwidth=B,
        center=C,
        dt=dt,
        log_step=log_step,
        engine=engine,
    )


def reconstruction_constant(bandwidth: float, center: float) -> float:
    """Morlet's admissibility constant K = ∫₀^∞ Ψ(ξ) dξ/ξ for pywt's cmorB-C.

    With the L2-normalised CWT W(a, b) (pywt convention) and an analytic wavelet,
    Σ_a W(a, b) a^(-1/2) Δln a → K x₊(b), x₊ the positive-frequency half of x, so

        x(b) = (2 / K) Re Σ_a W(a, b) a^(-1/2) Δln a.

    Parameters
    ----------
    bandwidth, center : float
        B and C of ``cmorB-C``.

    Returns
    -------
    K:
        Float (for cmor1.5-1.0, K ≈ 0.4782).

    Examples
    --------
    >>> bool(reconstruction_constant(1.5, 1.0) > 0)
    True

    References
    ----------
    Morlet's single-integral inverse; Mojahed, Bergman, Vakakis (2021), MSSP 156, 107691.
    """
    B, C = bandwidth, center

    def f(u: float) -> float:  # ξ = e^u, dξ/ξ = du
        return math.exp(-math.pi**2 * B * (math.exp(u) - C) ** 2)

    width = 1.0 / (math.pi * math.sqrt(2 * B) * C)
    u0 = math.log(C)
    # Ψ(0) = exp(-π²BC²) > 0 (3.7e-7 for cmor1.5-1.0): the Morlet wavelet is not strictly
    # admissible and the integrand has that plateau as ξ → 0; the integral stops at
    # ξ = C e^-12 (the plateau beyond adds < 1e-5 of K, below any scale grid's reach).
    from scipy import integrate

    val, _ = integrate.quad(f, u0 - 12.0, u0 + 40 * width, limit=400, points=[u0])
    return float(val)


def inverse_wavelet(spectrum: WaveletSpectrum, mask: np.ndarray | None = None, *, analytic: bool = False) -> np.ndarray:
    """Single-integral (Morlet) inverse of the CWT restricted to a mask.

    x_mask(b) = (2 / K) Re Σ_{a in mask(b)} W(a, b) a^(-1/2) Δln a.

    Because the sum is linear and cell-wise, masks that partition the
    (scale, time) plane give components that add up exactly to the full
    reconstruction (``mask=None``).

    Parameters
    ----------
    spectrum : WaveletSpectrum
        The forward transform.
    mask : numpy.ndarray or None
        Boolean array of the coefficients' shape (cells kept), or ``None`` for all.
    analytic : bool
        Return the complex (analytic) reconstruction instead of its real part; its
        modulus is the component's instantaneous amplitude.

    Returns
    -------
    x:
        Reconstructed signal on ``spectrum.t``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 40.0, 1 / 60)
    >>> x = np.cos(2 * np.pi * 0.5 * t)
    >>> back = inverse_wavelet(wavelet_spectrum(t, x, fmin=0.05, fmax=5.0))
    >>> bool(np.max(np.abs(back - x)[600:-600]) < 0.02)
    True

    References
    ----------
    A. Mojahed, L. A. Bergman, A. F. Vakakis (2021), MSSP 156, 107691 (inverse
    wavelet transform harmonic separation); paper appendix A1.
    """
    W = spectrum.coefficients
    if mask is None:
        z = (2.0 / reconstruction_constant(spectrum.bandwidth, spectrum.center)) * np.einsum(
            "j,jn->n", _inverse_weights(spectrum), W
        )
    else:
        z = _inverse_terms(spectrum, mask).sum(axis=0)
    return z if analytic else z.real


def _inverse_weights(spectrum: WaveletSpectrum) -> np.ndarray:
    """Quadrature weights Δln a / √a of Morlet's inverse (rectangle rule in ln a)."""
    return spectrum.log_step / np.sqrt(spectrum.scales)


def _inverse_terms(spectrum: WaveletSpectrum, mask: np.ndarray | None = None) -> np.ndarray:
    """Per-cell terms (2/K) W(a, b) Δln a / √a whose column sums give the inverse."""
    w = (2.0 / reconstruction_constant(spectrum.bandwidth, spectrum.center)) * _inverse_weights(spectrum)
    terms = spectrum.coefficients * w[:, None]
    if mask is not None:
        terms = np.where(mask, terms, 0.0)
    return terms
