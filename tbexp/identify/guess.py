"""The automatic starting point of the identification: frequency, damping, window, offset."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..signal._fitting import noise_level, spectral_peak, turning_points
from .response import _uniform

__all__ = ["InitialGuess", "initial_guess", "half_swing_decay"]


@dataclass(frozen=True)
class InitialGuess:
    """The automatic starting point of the least squares (and how it was found).

    Attributes
    ----------
    omega0 : float
        From the spectrum peak of θ(t) with sub-bin (parabolic, log-magnitude) refinement (rad/s).
    viscous, friction : float
        λ (1/s) and μ (rad/s²) from the half-swing amplitude recursion
        A_{k+1} = A_k e^{−λπ/(2ω)} − (μ/ω0²)(1 + e^{−λπ/(2ω)}) (exact for eq. 5).
    offset, theta0 : float
        Angle offset of the measurement (rad) and release angle about it (rad).
    decay_shape : str
        ``"exponential"`` (viscous-dominated), ``"linear"`` (friction-dominated) or ``"mixed"``.
    viscous_share : float
        Fraction of the amplitude loss per half swing due to λ at the mean amplitude.
    noise : float
        Estimated rms measurement noise of θ (rad), from third differences (robust, MAD).
    n_swings : int
        Number of half-swing amplitudes used.
    window : tuple of (float, float)
        (t_start, t_end) of the fit window (s), ending before the friction sticking.
    """

    omega0: float
    viscous: float
    friction: float
    offset: float
    theta0: float
    decay_shape: str
    viscous_share: float
    noise: float
    n_swings: int
    window: tuple[float, float]


def half_swing_decay(amplitudes: np.ndarray, omega: float) -> tuple[float, float, float]:
    """λ and μ from successive half-swing amplitudes (exact recursion of eq. 5).

    Between turning points the motion of eq. (5) is a damped oscillation about the shifted
    centre ±μ/ω0², so the amplitudes obey

        A_{k+1} = A_k q − (μ/ω0²)(1 + q),   q = e^{−λπ/(2ω_d)}.

    A straight-line fit of A_{k+1} against A_k gives q (viscous: exponential decay) and the
    intercept (friction: linear decay of 2μ/ω0² per half swing).

    Returns
    -------
    viscous, friction, viscous_share
        λ (1/s), μ (rad/s²), and the viscous fraction of the amplitude loss at the mean
        amplitude.
    """
    A = np.abs(np.asarray(amplitudes, float))
    if len(A) < 3:
        # two amplitudes: one ratio, attribute to friction and viscous equally is unfounded;
        # take the loss as friction (linear) — the least squares sorts it out
        if len(A) == 2:
            band = max(0.5 * (A[0] - A[1]) / 2.0, 0.0) * 2 / 2
            return 1e-4, band * omega**2, 0.0
        return 1e-3, 1e-3, 0.5
    slope, intercept = np.polyfit(A[:-1], A[1:], 1)
    slope = float(min(max(slope, 1e-6), 1.0))
    lam = max(-2.0 * omega * math.log(slope) / math.pi, 0.0)
    band = max(-intercept / (1.0 + slope), 0.0)
    mu = band * omega**2
    Am = float(np.mean(A))
    loss_v = Am * (1 - slope)
    loss_f = band * (1 + slope)
    share = loss_v / (loss_v + loss_f) if (loss_v + loss_f) > 0 else 0.5
    return lam, mu, float(share)


def initial_guess(
    record,
    *,
    theta0: float | None = None,
    fit_offset: bool = False,
    window: tuple[float, float] | None = None,
    stop_factor: float = 4.0,
) -> InitialGuess:
    """Automatic starting point for :func:`identify` (see :class:`InitialGuess`).

    Parameters
    ----------
    record : Record
        A measured free response (θ on a uniform grid), released from rest.
    theta0 : float or None
        Release angle (rad); default: the first sample.
    fit_offset : bool
        Whether the angle offset (the rest position) is a fitted parameter.
    window : tuple of (float, float) or None
        (t_start, t_end) of the fit (s); default: until the half-swing amplitude falls
        below ``stop_factor`` times the friction dead band μ/ω0² (or 10 noise levels).
    stop_factor : float
        See ``window``.

    Returns
    -------
    InitialGuess

    Raises
    ------
    ValueError
        When the record shows no oscillation, or is too short for one period.
    """
    t, y = _uniform(record)
    sigma = noise_level(y)
    span = float(np.ptp(y))
    floor = max(10.0 * sigma, 1e-9)
    if span < 2 * floor:
        raise ValueError(
            f"record shows no oscillation: peak-to-peak θ = {span:.3g} rad is within "
            f"{span / max(sigma, 1e-300):.3g} noise levels (noise ≈ {sigma:.3g} rad)"
        )
    tp_t, tp_v = turning_points(t, y, min_prominence=floor)
    if len(tp_t) == 0:
        raise ValueError(
            "record shows no oscillation: θ(t) has no turning point above the noise "
            f"(noise ≈ {sigma:.3g} rad, peak-to-peak {span:.3g} rad)"
        )
    if len(tp_t) < 2:
        raise ValueError(
            f"record too short for one period: {t[-1]:.3g} s holds only {len(tp_t)} turning "
            "point(s) after the release; identification needs at least one full swing "
            "(two turning points after t = 0)"
        )
    # offset from three consecutive turning points (cancels the linear friction decay)
    if fit_offset and len(tp_v) >= 3:
        mids = 0.25 * (tp_v[:-2] + 2 * tp_v[1:-1] + tp_v[2:])
        off = float(np.median(mids))
    elif fit_offset:
        off = float(0.5 * (tp_v[0] + tp_v[1]))
    else:
        off = 0.0
    # release angle from the first samples (released from rest: θ ≈ θ0 cos ω t)
    th0 = float(theta0) if theta0 is not None else float(np.mean(y[:3]) - off)
    # amplitudes per half swing, including the release
    amps = np.concatenate([[abs(th0)], np.abs(tp_v - off)])
    amp_t = np.concatenate([[0.0], tp_t])
    # frequency: spectrum peak over the oscillating part
    w_spec = 2 * math.pi / (2 * np.median(np.diff(amp_t))) if len(amp_t) > 2 else math.pi / tp_t[0]
    moving = t <= tp_t[-1]
    try:
        w = spectral_peak(t[moving], y[moving])
        if not (0.5 * w_spec < w < 2 * w_spec):  # a record of ~1 period: trust the swings
            w = w_spec
    except Exception:  # pragma: no cover - defensive
        w = w_spec
    lam, mu, share = half_swing_decay(amps, w)
    band = mu / w**2
    # fit window: end before the motion falls into the friction dead band (sticking)
    if window is not None:
        win = (float(window[0]), float(window[1]))
    else:
        thresh = max(stop_factor * band, floor)
        small = np.nonzero(amps < thresh)[0]
        t_end = float(amp_t[small[0] - 1]) if small.size and small[0] >= 3 else float(t[-1])
        win = (0.0, t_end)
    if share > 0.7:
        shape = "exponential"
    elif share < 0.3:
        shape = "linear"
    else:
        shape = "mixed"
    return InitialGuess(
        omega0=float(w),
        viscous=float(lam),
        friction=float(mu),
        offset=off,
        theta0=th0,
        decay_shape=shape,
        viscous_share=float(share),
        noise=sigma,
        n_swings=int(len(amps)),
        window=win,
    )
