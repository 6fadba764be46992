"""Ridge of the fundamental and harmonic separation by inverse wavelet transform.

θ'(t) = Σ_i θ'_i(t) (paper, appendix A1): the complex-Morlet CWT of θ' is split,
column by column, into bands around i × the fundamental ridge frequency f₁(t), and
each band is inverted with Morlet's single-integral formula
(:func:`tbexp.signal.wavelet.inverse_wavelet`). The bands and the residual
partition the (scale, time) plane, so components plus residual equal the full
reconstruction exactly (up to floating-point rounding).

References
----------
Mojahed, Tsakmakidis, Bergman, Vakakis, appendix A1 and Extended Data Figs. 1 and 3.
A. Mojahed, L. A. Bergman, A. F. Vakakis (2021), New inverse wavelet transform method
with broad application in dynamics, Mech. Syst. Signal Process. 156, 107691.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._grid import check_grid
from .wavelet import WaveletSpectrum, _inverse_terms, wavelet_spectrum

__all__ = [
    "Ridge",
    "HarmonicSeparation",
    "fundamental_ridge",
    "harmonic_ridge",
    "harmonic_masks",
    "separate_harmonics",
]


@dataclass(frozen=True, eq=False)
class Ridge:
    """Instantaneous frequency of one harmonic, from the scalogram maximum.

    Attributes
    ----------
    t : numpy.ndarray
        Time axis (s).
    frequency : numpy.ndarray
        Instantaneous frequency (Hz), refined between scales by a parabola through
        the amplitude maximum and its two neighbours in ln f.
    amplitude : numpy.ndarray
        Scalogram amplitude 2|W|/√a at the ridge (tone amplitude, signal units).
    index : numpy.ndarray
        Nearest scale index of the ridge in ``spectrum.frequencies``.
    order : int
        Harmonic order (1 for the fundamental).
    """

    t: np.ndarray
    frequency: np.ndarray
    amplitude: np.ndarray
    index: np.ndarray
    order: int = 1

    @property
    def angular_frequency(self) -> np.ndarray:
        """2π × frequency (rad/s)."""
        return 2.0 * math.pi * self.frequency


def _refine(logf: np.ndarray, amp: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Parabolic sub-bin refinement of a per-column maximum, in ln f."""
    n_f = amp.shape[0]
    cols = np.arange(amp.shape[1])
    i = np.clip(idx, 1, n_f - 2)
    y0, y1, y2 = amp[i - 1, cols], amp[i, cols], amp[i + 1, cols]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(den < 0, 0.5 * (y0 - y2) / den, 0.0)
    p = np.where((idx == i) & np.isfinite(p), np.clip(p, -0.5, 0.5), 0.0)
    step = logf[1] - logf[0]
    return np.exp(logf[i] + p * step)


def _track(amp: np.ndarray, allowed: np.ndarray, max_step: int) -> np.ndarray:
    """Argmax per column inside ``allowed``, continuous: from the strongest column
    outwards, each column searches only ±max_step scales around its neighbour."""
    a = np.where(allowed, amp, -np.inf)
    n_f, n = a.shape
    colmax = a.max(axis=0)
    start = int(np.argmax(colmax))
    idx = np.empty(n, dtype=int)
    idx[start] = int(np.argmax(a[:, start]))
    for direction in (1, -1):
        prev = idx[start]
        rng = range(start + 1, n) if direction == 1 else range(start - 1, -1, -1)
        for k in rng:
            lo, hi = max(0, prev - max_step), min(n_f, prev + max_step + 1)
            col = a[lo:hi, k]
            if np.isfinite(col).any():
                prev = lo + int(np.argmax(col))
            idx[k] = prev
    return idx


def fundamental_ridge(
    spectrum: WaveletSpectrum,
    *,
    band: tuple[float, float] | None = None,
    max_step: int = 1,
    min_amplitude: float = 1e-3,
) -> Ridge:
    """Ridge of the fundamental: its instantaneous frequency over time.

    The hardening (Case 2, frequency falls with time) and softening (Case 3, it rises
    as energy falls) signatures of Figs. 3d and 3f.

    Parameters
    ----------
    spectrum : WaveletSpectrum
        Wavelet spectrum of θ'.
    band : tuple[float, float] or None
        (fmin, fmax) Hz searched for the fundamental. Default: from half to √2 times the
        frequency with the largest time-integrated scalogram energy (the fundamental of an
        impacting record falls well below its energy-weighted frequency).
    max_step : int
        Continuity: the ridge moves by at most this many scales between samples.
    min_amplitude : float
        Where the ridge amplitude is below this fraction of its maximum (the pendulum
        has stopped, or not a cycle yet), the frequency is held at the nearest
        reliable value instead of following noise.

    Returns
    -------
    Ridge

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.signal import wavelet_spectrum
    >>> t = np.arange(0.0, 20.0, 1 / 60)
    >>> ridge = fundamental_ridge(wavelet_spectrum(t, np.cos(2 * np.pi * 0.5 * t), fmin=0.2, fmax=2.0))
    >>> bool(abs(np.median(ridge.frequency) - 0.5) < 0.02)
    True

    References
    ----------
    Paper Fig. 3 (insets of d, f).
    """
    f = spectrum.frequencies
    amp = spectrum.amplitude
    if band is None:
        f_peak = f[int(np.argmax((amp**2).sum(axis=1)))]
        # wide below: with impacts (hardening) the energy-weighted peak sits near the early,
        # high frequency, and the fundamental falls to ~0.55x of it as the impacts stop
        band = (f_peak / 2.0, f_peak * math.sqrt(2.0))
    allowed = np.broadcast_to(((f >= band[0]) & (f <= band[1]))[:, None], amp.shape)
    if not allowed.any():
        raise ValueError(f"no scale inside band {band}")
    idx = _track(amp, allowed, max_step)
    freq = _refine(np.log(f), amp, idx)
    cols = np.arange(amp.shape[1])
    ridge_amp = amp[idx, cols]
    ok = ridge_amp >= min_amplitude * ridge_amp.max()
    if ok.any() and not ok.all():
        good = np.nonzero(ok)[0]
        # nearest reliable sample (hold forward at the end, backward at the start)
        pos = np.clip(np.searchsorted(good, cols), 0, good.size - 1)
        prev = good[np.clip(pos - 1, 0, good.size - 1)]
        nxt = good[pos]
        near = np.where(np.abs(cols - prev) <= np.abs(nxt - cols), prev, nxt)
        freq = np.where(ok, freq, freq[near])
        idx = np.where(ok, idx, idx[near])
    return Ridge(t=spectrum.t, frequency=freq, amplitude=ridge_amp, index=idx, order=1)


def harmonic_ridge(spectrum: WaveletSpectrum, fundamental: Ridge, order: int) -> Ridge:
    """Ridge of the ``order``-th harmonic, searched around order × f₁(t).

    Each column is searched within the geometric midpoints to the neighbouring
    harmonics, f₁ √((i−½)·i) … f₁ √(i·(i+½)) — i.e. ± a quarter of the harmonic
    spacing in ln f — so that the ridge measures where the harmonic *is*, not where it
    is assumed to be.

    Parameters
    ----------
    spectrum : WaveletSpectrum
        Wavelet spectrum of θ' (a high-Q wavelet for weak harmonics, e.g. cmor10-1.0).
    fundamental : Ridge
        :func:`fundamental_ridge`.
    order : int
        Harmonic order i ≥ 1.

    Returns
    -------
    Ridge
        The ridge of harmonic ``order`` (its ``order`` field).

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.signal import fundamental_ridge, wavelet_spectrum
    >>> t = np.arange(0.0, 20.0, 1 / 60)
    >>> ws = wavelet_spectrum(t, np.cos(2 * np.pi * 0.5 * t) + 0.3 * np.cos(2 * np.pi * 1.5 * t), fmin=0.2, fmax=4.0)
    >>> third = harmonic_ridge(ws, fundamental_ridge(ws), 3)
    >>> bool(abs(np.median(third.frequency) - 1.5) < 0.05)
    True
    """
    f = spectrum.frequencies
    amp = spectrum.amplitude
    centre = order * fundamental.frequency
    lo = centre * math.sqrt((order - 0.5) / order)
    hi = centre * math.sqrt((order + 0.5) / order)
    allowed = (f[:, None] >= lo[None, :]) & (f[:, None] <= hi[None, :])
    a = np.where(allowed, amp, -np.inf)
    idx = np.argmax(a, axis=0)
    empty = ~allowed.any(axis=0)
    idx = np.where(empty, np.argmin(np.abs(np.log(f)[:, None] - np.log(centre)[None, :]), axis=0), idx)
    freq = _refine(np.log(f), amp, idx)
    cols = np.arange(amp.shape[1])
    return Ridge(t=spectrum.t, frequency=freq, amplitude=amp[idx, cols], index=idx, order=order)


def harmonic_masks(frequencies: np.ndarray, f1: np.ndarray, n_harmonics: int) -> np.ndarray:
    """Label every (scale, time) cell with the harmonic it belongs to (0: residual).

    Harmonic i owns f₁(t) √((i−1)i) < f ≤ f₁(t) √(i(i+1)) for i ≥ 2 and
    f₁/√2 < f ≤ f₁√2 for the fundamental: the geometric midpoints between
    neighbouring harmonics. Everything else (the very-low band, the harmonics above
    ``n_harmonics``, broadband impact content between them) is residual. The labels
    partition the plane, hence Σ components + residual = full reconstruction.

    Parameters
    ----------
    frequencies : numpy.ndarray
        Scale frequencies (Hz), shape (n_f,).
    f1 : numpy.ndarray
        Fundamental ridge frequency per time sample (Hz), shape (n,).
    n_harmonics : int
        Number of harmonics kept.

    Returns
    -------
    labels:
        int8 array (n_f, n).

    Examples
    --------
    >>> import numpy as np
    >>> labels = harmonic_masks(np.array([0.4, 0.5, 1.0, 1.5]), np.array([0.5]), 3)
    >>> labels.shape[0]
    4
    """
    r = frequencies[:, None] / f1[None, :]
    labels = np.zeros(r.shape, dtype=np.int8)
    for i in range(1, n_harmonics + 1):
        lo = math.sqrt((i - 1) * i) if i > 1 else 1.0 / math.sqrt(2.0)
        hi = math.sqrt(i * (i + 1))
        labels[(r > lo) & (r <= hi)] = i
    return labels


@dataclass(frozen=True, eq=False)
class HarmonicSeparation:
    """θ' split into harmonics θ'_i by inverse wavelet transform (Ext. Data Figs 1, 3).

    Attributes
    ----------
    t : numpy.ndarray
        Time axis (s).
    signal : numpy.ndarray
        The input θ' (rad/s).
    reconstruction : numpy.ndarray
        Inverse transform over all scales (what the scales can represent).
    components : numpy.ndarray
        θ'_i, shape (n_harmonics, n); row i−1 is harmonic i.
    amplitudes : numpy.ndarray
        |analytic θ'_i|: the instantaneous amplitude of each component, same shape.
    residual : numpy.ndarray
        What no mask holds: reconstruction − Σ components (computed from its own mask).
    orders : tuple[int, ...]
        (1, 2, …, n_harmonics).
    ridge : Ridge
        The fundamental ridge used for the masks.
    labels : numpy.ndarray
        int8 (n_f, n): which component owns each CWT cell (0 = residual).
    spectrum : WaveletSpectrum
        The wavelet spectrum inverted.
    """

    t: np.ndarray
    signal: np.ndarray
    reconstruction: np.ndarray
    components: np.ndarray
    amplitudes: np.ndarray
    residual: np.ndarray
    orders: tuple[int, ...]
    ridge: Ridge
    labels: np.ndarray
    spectrum: WaveletSpectrum

    def component(self, order: int) -> np.ndarray:
        """θ'_order (rad/s)."""
        return self.components[self.orders.index(order)]

    def component_magnitude(self, order: int) -> np.ndarray:
        """The scalogram of one component (its cells only), normalised by the full
        spectrum's maximum — panels (d), (f) of Ext. Data Figs 1 and 3. ``order=0``
        gives the residual's cells."""
        return np.where(self.labels == order, self.spectrum.magnitude, 0.0)

    @property
    def reconstruction_error(self) -> float:
        """Relative L2 error ‖reconstruction − θ'‖ / ‖θ'‖ over the whole record."""
        return float(np.linalg.norm(self.reconstruction - self.signal) / np.linalg.norm(self.signal))


def separate_harmonics(
    t: np.ndarray,
    theta_dot: np.ndarray,
    *,
    n_harmonics: int = 2,
    wavelet: str = "cmor8-1.0",
    fmin: float = 0.01,
    fmax: float | None = None,
    voices_per_octave: int = 16,
    engine: str = "fft",
    band: tuple[float, float] | None = None,
    spectrum: WaveletSpectrum | None = None,
) -> HarmonicSeparation:
    """Harmonic separation of θ' by inverse wavelet transform.

    Parameters
    ----------
    t, theta_dot : numpy.ndarray
        Uniform time grid (s) and angular velocity θ' (rad/s).
    n_harmonics : int
        Harmonics separated (the paper shows the fundamental and the 2nd).
    wavelet : str
        cmorB-C for the separation. The masks meet at the geometric midpoints between
        harmonics; the tightest gap that matters for the 2nd harmonic is to the 3rd,
        ½ ln(3/2) = 0.20 in ln f. B = 8 (relative bandwidth 1/(π√16) = 0.08) keeps a
        pure tone's share in its own mask ≥ 98.5 % for i ≤ 2 (B = 3: 89 %), at the
        cost of a time resolution √(B/2)/f ≈ 4.4 s at 0.45 Hz (2.2 s for the 2nd
        harmonic). A lower Q localises faster changes but leaks between harmonics.
    fmin, fmax : float
        Scale range (Hz). Wide by default (0.01 Hz to 0.48 × the sampling rate): the
        inverse only recovers what the scales cover — θ''s slow drift below fmin and
        the impact jumps' content above fmax are lost (the reconstruction error budget).
    voices_per_octave, engine : int, str
        See :func:`tbexp.signal.wavelet.wavelet_spectrum`.
    band : tuple[float, float] or None
        Search band of the fundamental ridge (Hz), see :func:`fundamental_ridge`.
    spectrum : WaveletSpectrum or None
        A precomputed spectrum (then wavelet/fmin/fmax/… are ignored).

    Returns
    -------
    HarmonicSeparation

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 40.0, 1 / 60)
    >>> x = np.cos(2 * np.pi * 0.5 * t) + 0.2 * np.cos(2 * np.pi * 1.5 * t)
    >>> sep = separate_harmonics(t, x, n_harmonics=3, fmin=0.1, fmax=5.0)
    >>> sep.orders, sep.components.shape[1] == t.size
    ((1, 2, 3), True)

    References
    ----------
    Paper appendix A1, eq. (3) context; Mojahed, Bergman, Vakakis (2021), MSSP 156,
    107691.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(theta_dot, dtype=float)
    dt = check_grid(t)
    if spectrum is None:
        if fmax is None:
            fmax = 0.48 / dt
        spectrum = wavelet_spectrum(
            t, x, wavelet=wavelet, fmin=fmin, fmax=fmax, voices_per_octave=voices_per_octave, engine=engine
        )
    ridge = fundamental_ridge(spectrum, band=band)
    labels = harmonic_masks(spectrum.frequencies, ridge.frequency, n_harmonics)
    # Each label occupies a contiguous run of scales per column, so every component
    # is a difference of cumulative sums over the (weighted) scales: one pass.
    terms = _inverse_terms(spectrum)
    zero = np.zeros((1, x.size), dtype=complex)
    cum = np.concatenate([zero, np.cumsum(terms, axis=0)])  # cum[j] = Σ_{k<j}
    cols = np.arange(x.size)
    full_z = cum[-1]
    comps = np.empty((n_harmonics, x.size))
    amps = np.empty((n_harmonics, x.size))
    held = np.zeros(x.size, dtype=complex)
    for i in range(1, n_harmonics + 1):
        m = labels == i
        has = m.any(axis=0)
        first = np.where(has, np.argmax(m, axis=0), 0)
        count = m.sum(axis=0)
        z = np.where(has, cum[first + count, cols] - cum[first, cols], 0.0)
        comps[i - 1] = z.real
        amps[i - 1] = np.abs(z)
        held += z
    full = full_z.real
    residual = (full_z - held).real  # the cells of label 0, by the partition
    return HarmonicSeparation(
        t=t,
        signal=x,
        reconstruction=full,
        components=comps,
        amplitudes=amps,
        residual=residual,
        orders=tuple(range(1, n_harmonics + 1)),
        ridge=ridge,
        labels=labels,
        spectrum=spectrum,
    )
