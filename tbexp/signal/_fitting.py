"""General helpers for fitting sampled oscillations: noise level, turning points, spectral peak, low-pass.

Pure functions on uniformly sampled arrays (the caller checks the grid), used by the
identification (:mod:`tbexp.identify`) and available to any analysis of a free response.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["noise_level", "turning_points", "spectral_peak", "lowpass"]


def noise_level(theta: np.ndarray) -> float:
    """Robust rms of the white measurement noise of a smooth, densely sampled θ (rad).

    The third difference of a slowly varying signal is almost pure noise with variance
    20 σ²; the MAD makes it insensitive to the kinks at impacts.

    Parameters
    ----------
    theta : numpy.ndarray
        Densely sampled, smooth signal plus white noise.

    Returns
    -------
    float
        The estimated rms of the noise (same unit as ``theta``).

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.signal import noise_level
    >>> t = np.arange(24000) / 240.0
    >>> y = np.sin(t) + np.random.default_rng(0).normal(0, 1e-4, t.size)
    >>> bool(abs(noise_level(y) / 1e-4 - 1) < 0.05)
    True
    """
    d3 = np.diff(np.asarray(theta, float), 3)
    if d3.size == 0:
        return 0.0
    mad = np.median(np.abs(d3 - np.median(d3)))
    return float(1.4826 * mad / math.sqrt(20.0))


def turning_points(t: np.ndarray, theta: np.ndarray, *, min_prominence: float) -> tuple[np.ndarray, np.ndarray]:
    """Interior extrema of θ(t) (turning points, θ' = 0) with parabolic sub-sample refinement.

    Parameters
    ----------
    t, theta : numpy.ndarray
        Uniformly sampled time (s) and angle (rad).
    min_prominence : float
        Minimum prominence (rad) of a turning point (a few noise levels).

    Returns
    -------
    times, values : numpy.ndarray
        Turning-point times and angles, in time order (alternating maxima and minima).

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.signal import turning_points
    >>> t = np.arange(2400) / 240.0
    >>> times, values = turning_points(t, np.cos(np.pi * t), min_prominence=0.1)
    >>> np.round(times[:3], 6).tolist(), np.round(values[:3], 4).tolist()
    ([1.0, 2.0, 3.0], [-1.0, 1.0, -1.0])
    """
    t = np.asarray(t, float)
    y = np.asarray(theta, float)
    dt = float(t[1] - t[0])
    # light smoothing against noise for locating extrema (values refined on raw data)
    k = max(1, int(round(0.04 / dt)) | 1)
    ys = np.convolve(y, np.ones(k) / k, mode="same") if k > 1 else y
    dist = max(1, int(round(0.2 / dt)))
    from scipy import signal  # on first use: importing scipy.signal costs about a second

    out_t, out_v = [], []
    for sgn in (1.0, -1.0):
        idx, _ = signal.find_peaks(sgn * ys, prominence=min_prominence, distance=dist)
        for i in idx:
            if i < k or i > len(y) - 1 - k:
                continue
            # quadratic fit on raw samples within ±0.1 s (robust to noise, sub-sample)
            h = max(2, int(round(0.1 / dt)))
            lo, hi = max(0, i - h), min(len(y), i + h + 1)
            tt = t[lo:hi] - t[i]
            c = np.polyfit(tt, y[lo:hi], 2)
            if c[0] * sgn < 0:
                tv = -c[1] / (2 * c[0])
                if abs(tv) <= tt[-1]:
                    out_t.append(t[i] + tv)
                    out_v.append(np.polyval(c, tv))
                    continue
            out_t.append(t[i])
            out_v.append(y[i])
    order = np.argsort(out_t)
    return np.asarray(out_t)[order], np.asarray(out_v)[order]


def spectral_peak(t: np.ndarray, y: np.ndarray, *, pad: int = 8) -> float:
    """Angular frequency (rad/s) of the spectrum peak of y(t), with sub-bin refinement.

    Hann window, zero padding ×``pad``, then a parabola through the log-magnitudes of the
    peak bin and its neighbours (exact for a Gaussian peak, ≲ 1e-3 bin for the Hann main lobe).

    Parameters
    ----------
    t, y : numpy.ndarray
        Uniformly sampled time (s) and signal.
    pad : int
        Zero-padding factor of the FFT.

    Returns
    -------
    float
        The peak's angular frequency (rad/s).

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.signal import spectral_peak
    >>> t = np.arange(4800) / 240.0
    >>> round(spectral_peak(t, np.cos(2.8247 * t)), 3)
    2.825
    """
    y = np.asarray(y, float) - np.mean(y)
    n = len(y)
    dt = float(t[1] - t[0])
    nfft = int(2 ** math.ceil(math.log2(max(n * pad, 16))))
    spec = np.abs(np.fft.rfft(y * np.hanning(n), nfft))
    spec[0] = 0.0
    k = int(np.argmax(spec))
    if 0 < k < len(spec) - 1 and spec[k - 1] > 0 and spec[k + 1] > 0:
        a, b, c = np.log(spec[k - 1 : k + 2])
        den = a - 2 * b + c
        delta = 0.5 * (a - c) / den if den != 0 else 0.0
    else:
        delta = 0.0
    return float(2 * math.pi * (k + delta) / (nfft * dt))


def lowpass(y: np.ndarray, dt: float, cutoff: float = 10.0, order: int = 3) -> np.ndarray:
    """Zero-phase Butterworth low-pass of a uniformly sampled signal.

    Parameters
    ----------
    y : numpy.ndarray
        Samples.
    dt : float
        Sampling interval (s).
    cutoff : float
        Cut-off frequency (Hz), below the Nyquist frequency.
    order : int
        Butterworth order (applied forward and backward: the effective order doubles).

    Returns
    -------
    numpy.ndarray
        The filtered samples (``scipy.signal.sosfiltfilt``).

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.signal import lowpass
    >>> t = np.arange(2400) / 240.0
    >>> y = lowpass(np.sin(2 * np.pi * 0.5 * t) + np.sin(2 * np.pi * 50 * t), 1 / 240.0, 10.0)
    >>> bool(np.max(np.abs(y[240:-240] - np.sin(2 * np.pi * 0.5 * t[240:-240]))) < 1e-3)
    True
    """
    from scipy import signal

    sos = signal.butter(order, cutoff, btype="low", fs=1.0 / dt, output="sos")
    return signal.sosfiltfilt(sos, y)
