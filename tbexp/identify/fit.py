"""Identification of ω0, λ, μ from a measured free response (paper eq. 5, appendix A4).

The paper's "time series reconciliation": the reduced-order model

    θ'' + λ θ' + ω0² θ + μ sgn(θ') = 0,   θ(0) = θ0,  θ'(0) = 0          (eq. 5)

is matched to the measured angle θ(t) by least squares on the response, solved exactly
(:func:`tbexp.model.exact.solve_exact`, closed form between events). The identified values
of the paper are λ = 0.0056 1/s, ω0 = 2.8247 rad/s, μ = 0.0056 rad/s² (6° test), validated
on a 15° test with R² = 0.9967 (Extended Data Fig. 6).

Everything here is pure: arrays and records in, frozen dataclasses out (no files, no
tracking). See ``docs/identification.md`` for the user's guide.

References
----------
Mojahed, Tsakmakidis, Bergman, Vakakis, *Exceeding the classical time-bandwidth product in
nonlinear time-invariant systems*: eq. (5) (reduced-order model), eq. (6) (impacts),
appendix A3 (measurement chain), appendix A4 (system identification, validation R²).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from scipy import optimize, signal

from ..model.exact import solve_exact
from ..model.pendulum import PendulumModel

__all__ = [
    "InitialGuess",
    "Identification",
    "Validation",
    "identify",
    "validate",
    "initial_guess",
    "noise_level",
    "turning_points",
    "spectral_peak",
    "half_swing_decay",
    "model_response",
    "case_config",
    "case_yaml",
    "velocity_acceleration",
]

# --------------------------------------------------------------------------------------
# signal helpers (another engineer's tbexp.signal when present, else private fallbacks)
# --------------------------------------------------------------------------------------


def _velocity_acceleration_fallback(t, theta, cutoff=10.0, order=3):
    """Private fallback of ``tbexp.signal.differentiate.velocity_acceleration`` (appendix A3).

    Differentiate θ, low-pass the velocity with a zero-phase Butterworth filter (order
    ``order``, cut-off ``cutoff`` Hz), differentiate the filtered velocity.
    """
    t = np.asarray(t, float)
    theta = np.asarray(theta, float)
    dt = float(t[1] - t[0])
    fs = 1.0 / dt
    omega = np.gradient(theta, dt)
    if cutoff is not None and cutoff < 0.5 * fs:
        sos = signal.butter(order, cutoff, btype="low", fs=fs, output="sos")
        padlen = min(3 * (2 * len(sos) + 1), len(omega) - 1)
        omega = signal.sosfiltfilt(sos, omega, padlen=padlen)
    alpha = np.gradient(omega, dt)
    return omega, alpha


def velocity_acceleration(t, theta, cutoff: float = 10.0, order: int = 3):
    """θ' and θ'' of a measured angle, as the paper's measurement chain (appendix A3).

    Uses :func:`tbexp.signal.differentiate.velocity_acceleration` when that module exists,
    else a private fallback with the same definition (differentiate, 3rd-order 10 Hz
    zero-phase Butterworth, differentiate again).

    Returns
    -------
    omega, alpha : ndarray
    """
    try:
        from ..signal.differentiate import velocity_acceleration as va  # type: ignore
    except ImportError:
        va = _velocity_acceleration_fallback
    return va(t, theta, cutoff=cutoff, order=order)


# --------------------------------------------------------------------------------------
# result dataclasses
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InitialGuess:
    """The automatic starting point of the least squares (and how it was found).

    Attributes
    ----------
    omega0:
        From the spectrum peak of θ(t) with sub-bin (parabolic, log-magnitude) refinement (rad/s).
    viscous, friction:
        λ (1/s) and μ (rad/s²) from the half-swing amplitude recursion
        A_{k+1} = A_k e^{−λπ/(2ω)} − (μ/ω0²)(1 + e^{−λπ/(2ω)}) (exact for eq. 5).
    offset, theta0:
        Angle offset of the measurement (rad) and release angle about it (rad).
    decay_shape:
        ``"exponential"`` (viscous-dominated), ``"linear"`` (friction-dominated) or ``"mixed"``.
    viscous_share:
        Fraction of the amplitude loss per half swing due to λ at the mean amplitude.
    noise:
        Estimated rms measurement noise of θ (rad), from third differences (robust, MAD).
    n_swings:
        Number of half-swing amplitudes used.
    window:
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


@dataclass(frozen=True, eq=False)
class Identification:
    """Identified parameters of eq. (5) with their standard uncertainties.

    Attributes
    ----------
    omega0, viscous, friction:
        ω0 (rad/s), λ (1/s), μ (rad/s²).
    offset:
        Constant angle offset of the measurement (rad; 0 and not fitted unless ``fit_offset``).
    theta0:
        Release angle about the offset (rad).
    omega0_std, viscous_std, friction_std, offset_std, theta0_std:
        Standard uncertainties from the Jacobian at the solution, cov = s² (JᵀJ)⁻¹ with
        s² = SS_res / (n − p). They assume white, uncorrelated residuals (see
        ``residual_autocorr``); 0 for a parameter that was held fixed.
    names:
        The fitted parameters, in the order of ``covariance`` and ``correlation``.
    covariance, correlation:
        p × p matrices of the fitted parameters.
    r2:
        Coefficient of determination of θ(t) in the fit window, 1 − SS_res/SS_tot.
    residual_rms:
        rms of the residual θ_measured − θ_model (rad).
    n:
        Number of samples in the fit.
    window:
        (t_start, t_end) of the fit (s).
    residual_autocorr:
        Lag-1 autocorrelation of the residuals (≈ 0 for white noise; near 1 means model
        error dominates and the uncertainties are too small).
    initial:
        The :class:`InitialGuess` used.
    stiffness:
        ``"linear"`` (eq. 5) or ``"sin"``.
    nfev, success, message:
        From :func:`scipy.optimize.least_squares`.
    """

    omega0: float
    viscous: float
    friction: float
    offset: float
    theta0: float
    omega0_std: float
    viscous_std: float
    friction_std: float
    offset_std: float
    theta0_std: float
    names: tuple[str, ...]
    covariance: np.ndarray
    correlation: np.ndarray
    r2: float
    residual_rms: float
    n: int
    window: tuple[float, float]
    residual_autocorr: float
    initial: InitialGuess
    stiffness: str = "linear"
    nfev: int = 0
    success: bool = True
    message: str = ""

    def corr(self, a: str, b: str) -> float:
        """Correlation coefficient between two fitted parameters (by name)."""
        i, j = self.names.index(a), self.names.index(b)
        return float(self.correlation[i, j])

    def std(self, name: str) -> float:
        """Standard uncertainty of a parameter by name."""
        return float(getattr(self, f"{name}_std"))

    def relative_std(self, name: str) -> float:
        """Relative standard uncertainty |σ/value| of a parameter."""
        v = getattr(self, name)
        return float(abs(self.std(name) / v)) if v else float("inf")

    @property
    def dead_band(self) -> float:
        """Friction dead band half-width μ/ω0² (rad): where the pendulum sticks."""
        return self.friction / self.omega0**2

    def model(self, **barrier: Any) -> PendulumModel:
        """The identified :class:`PendulumModel` (pass ``clearance=``, ``restitution=``… for a barrier)."""
        return PendulumModel.from_params(
            omega0=self.omega0,
            viscous=self.viscous,
            friction=self.friction,
            stiffness=self.stiffness,
            **barrier,
        )

    def as_dict(self) -> dict[str, float]:
        """Flat, loggable summary (values, uncertainties, correlations, fit quality)."""
        d: dict[str, float] = {}
        for name in ("omega0", "viscous", "friction", "offset", "theta0"):
            d[name] = float(getattr(self, name))
            d[f"{name}_std"] = float(getattr(self, f"{name}_std"))
        for i, a in enumerate(self.names):
            for j in range(i + 1, len(self.names)):
                d[f"corr_{a}_{self.names[j]}"] = float(self.correlation[i, j])
        d.update(
            r2=float(self.r2),
            residual_rms=float(self.residual_rms),
            n=float(self.n),
            window_start=float(self.window[0]),
            window_end=float(self.window[1]),
            residual_autocorr=float(self.residual_autocorr),
            dead_band=float(self.dead_band),
            guess_omega0=float(self.initial.omega0),
            guess_viscous=float(self.initial.viscous),
            guess_friction=float(self.initial.friction),
            guess_viscous_share=float(self.initial.viscous_share),
            noise_estimate=float(self.initial.noise),
        )
        return d


@dataclass(frozen=True, eq=False)
class Validation:
    """Identified parameters checked against another record (paper appendix A4).

    Attributes
    ----------
    r2:
        Coefficient of determination of θ(t) over the whole record, 1 − SS_res/SS_tot
        (the paper's figure of merit: 0.9967 on its 15° test).
    residual_rms:
        rms of θ_measured − θ_model (rad).
    n:
        Number of samples.
    theta0:
        Release angle used for the prediction (rad, about the offset).
    t, theta_measured, theta_model:
        The compared series (s, rad; the model includes the offset).
    """

    r2: float
    residual_rms: float
    n: int
    theta0: float
    t: np.ndarray
    theta_measured: np.ndarray
    theta_model: np.ndarray


# --------------------------------------------------------------------------------------
# pure building blocks
# --------------------------------------------------------------------------------------


def noise_level(theta: np.ndarray) -> float:
    """Robust rms of the white measurement noise of a smooth, densely sampled θ (rad).

    The third difference of a slowly varying signal is almost pure noise with variance
    20 σ²; the MAD makes it insensitive to the kinks at impacts.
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
    t, theta:
        Uniformly sampled time (s) and angle (rad).
    min_prominence:
        Minimum prominence (rad) of a turning point (a few noise levels).

    Returns
    -------
    times, values : ndarray
        Turning-point times and angles, in time order (alternating maxima and minima).
    """
    t = np.asarray(t, float)
    y = np.asarray(theta, float)
    dt = float(t[1] - t[0])
    # light smoothing against noise for locating extrema (values refined on raw data)
    k = max(1, int(round(0.04 / dt)) | 1)
    ys = np.convolve(y, np.ones(k) / k, mode="same") if k > 1 else y
    dist = max(1, int(round(0.2 / dt)))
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


def model_response(
    t: np.ndarray,
    *,
    omega0: float,
    viscous: float,
    friction: float,
    theta0: float,
    offset: float = 0.0,
    stiffness: str = "linear",
    clearance: float | None = None,
    restitution: float = 0.6,
    barrier_side: int = -1,
    length: float = 1.168,
) -> np.ndarray:
    """θ(t) of eq. (5) (with the eq. 6 barrier when ``clearance`` is set), plus the offset.

    ``t`` must be uniform and start at the release (t[0] = 0 after shifting).
    """
    t = np.asarray(t, float)
    n = len(t)
    dt = float(t[1] - t[0])
    rate = 1.0 / dt
    duration = (n - 1) * dt
    model = PendulumModel.from_params(
        omega0=omega0,
        viscous=viscous,
        friction=friction,
        stiffness=stiffness,
        clearance=clearance,
        restitution=restitution,
        barrier_side=barrier_side,
        length=length,
    )
    if model.is_linear:
        out = solve_exact(model, theta0, duration=duration, rate=rate)
    else:
        from ..model.general import solve_general

        out = solve_general(model, theta0, duration=duration, rate=rate)
    th = out[1]
    if len(th) != n:  # rounding of duration·rate
        th = np.interp(np.arange(n) * dt, out[0], th)
    return th + offset


def _uniform(record) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(record.t, float)
    y = np.asarray(record.theta, float)
    if t.ndim != 1 or len(t) != len(y):
        raise ValueError("record.t and record.theta must be 1-D arrays of equal length")
    if len(t) < 16:
        raise ValueError(f"record too short for identification: {len(t)} samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("record.theta contains NaN or inf samples; clean or trim the record first")
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * np.mean(dt) + 1e-12:
        raise ValueError("record.t must be uniformly sampled and increasing")
    return t - t[0], y


def initial_guess(
    record,
    *,
    theta0: float | None = None,
    fit_offset: bool = False,
    window: tuple[float, float] | None = None,
    stop_factor: float = 4.0,
) -> InitialGuess:
    """Automatic starting point for :func:`identify` (see :class:`InitialGuess`).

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
        if small.size and small[0] >= 3:
            t_end = float(amp_t[small[0] - 1])
        else:
            t_end = float(t[-1])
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


# --------------------------------------------------------------------------------------
# identification
# --------------------------------------------------------------------------------------

_ORDER = ("omega0", "viscous", "friction", "theta0", "offset")


def identify(
    record,
    *,
    theta0: float | None = None,
    fit_offset: bool = False,
    model: str = "linear",
    window: tuple[float, float] | None = None,
    rel_step: float = 1e-6,
    max_nfev: int = 200,
    initial: Mapping[str, float] | None = None,
) -> Identification:
    """Identify ω0, λ, μ of eq. (5) from a measured θ(t) (the paper's time series reconciliation).

    Parameters
    ----------
    record:
        A :class:`tbexp.record.Record` (or anything with uniform ``t`` and ``theta``),
        starting at the release from rest.
    theta0:
        Release angle (rad) about the offset; ``None`` (default): fitted, starting from the
        first samples.
    fit_offset:
        Also fit a constant angle offset of the measurement (rest point not exactly at 0).
    model:
        ``"linear"`` (eq. 5, exact solver, fast) or ``"sin"`` (ω0² sin θ, event-driven
        DOP853; orders of magnitude slower).
    window:
        (t_start, t_end) of the fit (s). Default: from the release until the half-swing
        amplitude falls below max(4 μ/ω0², 10 noise levels), so the friction sticking
        (where the response is not smooth in the parameters: the number of swings before
        sticking is an integer) lies outside the fit.
    rel_step:
        Relative step of the central finite differences of the Jacobian. The exact solver
        is accurate to machine precision, so 1e-6 keeps round-off (~1e-10) and truncation
        (~1e-12) far below the noise; the window keeps the steps away from the stick event.
    max_nfev:
        Limit of model evaluations of :func:`scipy.optimize.least_squares`.
    initial:
        Override of any initial guess by name (``omega0``, ``viscous``, ``friction``,
        ``theta0``, ``offset``).

    Returns
    -------
    Identification
        Values, standard uncertainties from cov = s² (JᵀJ)⁻¹, correlation matrix, R², rms
        residual, and the initial guesses.

    Raises
    ------
    ValueError
        No oscillation in the record, record shorter than one period, bad sampling.

    References
    ----------
    Paper eq. (5) and appendix A4 (λ = 0.0056 1/s, ω0 = 2.8247 rad/s, μ = 0.0056 rad/s²
    from the 6° test).
    """
    if model not in ("linear", "sin"):
        raise ValueError(f"model must be 'linear' or 'sin', got {model!r}")
    t, y = _uniform(record)
    guess = initial_guess(record, theta0=theta0, fit_offset=fit_offset, window=window)
    start = {
        "omega0": guess.omega0,
        "viscous": max(guess.viscous, 1e-5),
        "friction": max(guess.friction, 1e-5),
        "theta0": guess.theta0,
        "offset": guess.offset,
    }
    if initial:
        unknown = set(initial) - set(start)
        if unknown:
            raise ValueError(f"unknown initial guess(es) {sorted(unknown)}; known: {list(start)}")
        start.update({k: float(v) for k, v in initial.items()})
    names = ["omega0", "viscous", "friction"]
    if theta0 is None:
        names.append("theta0")
    if fit_offset:
        names.append("offset")
    fixed = {k: start[k] for k in _ORDER if k not in names}
    if theta0 is not None:
        fixed["theta0"] = float(theta0)
    if not fit_offset:
        fixed["offset"] = 0.0

    t0w, t1w = guess.window
    i0 = int(np.searchsorted(t, t0w - 1e-12))
    i1 = int(np.searchsorted(t, t1w + 1e-12))
    n_model = i1  # simulate from the release to the window end
    tt = t[:n_model]
    yy = y[i0:i1]
    if len(yy) <= len(names) + 2:
        raise ValueError(f"fit window {guess.window} holds too few samples ({len(yy)})")

    def unpack(x):
        p = dict(fixed)
        p.update(zip(names, x))
        return p

    def resid(x):
        p = unpack(x)
        th = model_response(
            tt,
            omega0=p["omega0"],
            viscous=p["viscous"],
            friction=p["friction"],
            theta0=p["theta0"],
            offset=p["offset"],
            stiffness=model,
        )
        return th[i0:] - yy

    x0 = np.array([start[k] for k in names], float)
    scale = np.array([max(abs(v), s) for v, s in zip(x0, _scales(names, guess))])
    h = rel_step * scale

    def jac(x):
        J = np.empty((len(yy), len(x)))
        for j in range(len(x)):
            xp = x.copy()
            xm = x.copy()
            xp[j] += h[j]
            xm[j] -= h[j]
            if names[j] in ("viscous", "friction") and xm[j] < 0:
                xm[j] = x[j]
                J[:, j] = (resid(xp) - resid(xm)) / h[j]
            else:
                J[:, j] = (resid(xp) - resid(xm)) / (2 * h[j])
        return J

    lo = np.array([0.0 if k in ("omega0", "viscous", "friction") else -np.inf for k in names])
    hi = np.full(len(names), np.inf)
    x0 = np.clip(x0, lo + 1e-12, hi)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sol = optimize.least_squares(
            resid,
            x0,
            jac=jac,
            bounds=(lo, hi),
            x_scale=scale,
            method="trf",
            max_nfev=max_nfev,
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
        )
    x = sol.x
    r = sol.fun
    J = jac(x)
    n, p = J.shape
    ss = float(r @ r)
    s2 = ss / max(n - p, 1)
    cov = s2 * _inv_normal(J)
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    sstot = float(np.sum((yy - yy.mean()) ** 2))
    r2 = 1.0 - ss / sstot if sstot > 0 else float("nan")
    ac = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if n > 3 and np.std(r) > 0 else 0.0
    vals = unpack(x)
    stds = {k: 0.0 for k in _ORDER}
    stds.update({k: float(s) for k, s in zip(names, sd)})
    return Identification(
        omega0=float(vals["omega0"]),
        viscous=float(vals["viscous"]),
        friction=float(vals["friction"]),
        offset=float(vals["offset"]),
        theta0=float(vals["theta0"]),
        omega0_std=stds["omega0"],
        viscous_std=stds["viscous"],
        friction_std=stds["friction"],
        offset_std=stds["offset"],
        theta0_std=stds["theta0"],
        names=tuple(names),
        covariance=cov,
        correlation=corr,
        r2=float(r2),
        residual_rms=float(math.sqrt(ss / n)),
        n=int(n),
        window=(float(t[i0]), float(t[i1 - 1])),
        residual_autocorr=ac,
        initial=guess,
        stiffness=model,
        nfev=int(sol.nfev),
        success=bool(sol.success),
        message=str(sol.message),
    )


def _scales(names: Sequence[str], guess: InitialGuess) -> list[float]:
    """Typical magnitudes of the parameters (floors of the finite-difference steps)."""
    amp = max(abs(guess.theta0), 1e-3)
    table = {
        "omega0": 1.0,
        "viscous": 1e-3,
        "friction": 1e-3,
        "theta0": amp,
        "offset": amp,
    }
    return [table[k] for k in names]


def _inv_normal(J: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ by SVD (pseudo-inverse on a rank-deficient Jacobian)."""
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    tol = s.max() * max(J.shape) * np.finfo(float).eps if s.size else 0.0
    inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0) ** 2, 0.0)
    return (vt.T * inv) @ vt


# --------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------


def _params_of(params) -> dict[str, Any]:
    if isinstance(params, Identification):
        return dict(
            omega0=params.omega0,
            viscous=params.viscous,
            friction=params.friction,
            offset=params.offset,
            stiffness=params.stiffness,
        )
    if isinstance(params, PendulumModel):
        d = params.params()
        return dict(omega0=d["omega0"], viscous=d["viscous"], friction=d["friction"], offset=0.0, stiffness=d["stiffness"])
    if isinstance(params, Mapping):
        return dict(
            omega0=float(params["omega0"]),
            viscous=float(params["viscous"]),
            friction=float(params["friction"]),
            offset=float(params.get("offset", 0.0)),
            stiffness=str(params.get("stiffness", "linear")),
        )
    raise TypeError(f"params must be an Identification, a PendulumModel or a mapping, got {type(params).__name__}")


def release_angle(t: np.ndarray, theta: np.ndarray, omega0: float, offset: float = 0.0, *, fraction: float = 0.1) -> float:
    """Release angle (rad, about the offset) from the first part of a swing.

    Released from rest, θ(t) − offset ≈ θ0 cos(ω0 t) over the first ``fraction`` of a
    period (damping and friction change this by < 1e-4 relative); θ0 by linear least squares.
    """
    t = np.asarray(t, float) - t[0]
    T = 2 * math.pi / omega0
    m = t <= fraction * T
    if m.sum() < 3:
        m = slice(0, 3)
    c = np.cos(omega0 * t[m])
    return float(np.dot(np.asarray(theta)[m] - offset, c) / np.dot(c, c))


def validate(params, record, *, theta0: float | None = None) -> Validation:
    """Predict a record with identified parameters and score it by R² (paper appendix A4).

    Parameters
    ----------
    params:
        An :class:`Identification`, a :class:`PendulumModel`, or a mapping with ``omega0``,
        ``viscous``, ``friction`` (and optionally ``offset``).
    record:
        The validation record (a different test: the paper uses 15° after identifying on 6°).
    theta0:
        Release angle (rad, about the offset). Default: from the first tenth of a period of
        the record (:func:`release_angle`); no other parameter is adjusted.

    Returns
    -------
    Validation
        R² = 1 − SS_res/SS_tot of θ(t) over the whole record, rms residual, the series.

    References
    ----------
    Paper appendix A4 and Extended Data Fig. 6 (R² = 0.9967 on the 15° test).
    """
    p = _params_of(params)
    t, y = _uniform(record)
    th0 = float(theta0) if theta0 is not None else release_angle(t, y, p["omega0"], p["offset"])
    th = model_response(
        t,
        omega0=p["omega0"],
        viscous=p["viscous"],
        friction=p["friction"],
        theta0=th0,
        offset=p["offset"],
        stiffness=p["stiffness"],
    )
    res = y - th
    ss = float(res @ res)
    sstot = float(np.sum((y - y.mean()) ** 2))
    if sstot <= 0:
        raise ValueError("validation record is constant: R² undefined")
    return Validation(
        r2=1.0 - ss / sstot,
        residual_rms=math.sqrt(ss / len(y)),
        n=len(y),
        theta0=th0,
        t=np.asarray(record.t, float),
        theta_measured=y,
        theta_model=th,
    )


# --------------------------------------------------------------------------------------
# case config (the runner's format, conf/case/case1.yaml)
# --------------------------------------------------------------------------------------


def case_config(
    ident: Identification,
    *,
    name: str = "mycase",
    description: str | None = None,
    length: float = 1.168,
    barrier: Mapping[str, Any] | None = None,
    angles_deg: Sequence[float] = (0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.0, 6.9, 8.6, 9.6, 11.2, 15.0),
) -> dict[str, Any]:
    """The identified values as a case mapping in the format of ``conf/case/case1.yaml``.

    ``barrier`` (optional) overrides the barrier block (``enabled``, ``clearance``,
    ``restitution``, ``side``, ``chatter_velocity``); by default it is disabled (Case 1).
    """
    bar = {"enabled": False, "clearance": 0.03, "restitution": 0.6, "side": -1, "chatter_velocity": 1.0e-6}
    if barrier:
        bar.update(dict(barrier))
    return {
        "name": str(name),
        "description": description or f"{name}: identified from a measured record (tbexp.identify)",
        "stiffness": ident.stiffness,
        "omega0": float(ident.omega0),
        "viscous": float(ident.viscous),
        "friction": float(ident.friction),
        "length": float(length),
        "barrier": bar,
        "magnets": {"model": "none"},
        "angles_deg": [float(a) for a in angles_deg],
    }


def _yfloat(x: float) -> str:
    """A float as YAML 1.1 reads it back as a float (PyYAML needs a dot in ``1.0e-06``)."""
    r = repr(float(x))
    if "e" in r and "." not in r.split("e")[0]:
        m, e = r.split("e")
        r = f"{m}.0e{e}"
    return r


def case_yaml(ident: Identification, **kwargs: Any) -> str:
    """:func:`case_config` as YAML text with the uncertainties in comments (no file I/O)."""
    import yaml

    cfg = case_config(ident, **kwargs)
    b = cfg["barrier"]
    desc = yaml.safe_dump(cfg["description"], default_style='"', width=10_000).strip()
    head = (
        f"# {cfg['name']}: identified by tbexp.identify (paper eq. 5, appendix A4).\n"
        f"# fit: R² = {ident.r2:.6f}, residual rms = {math.degrees(ident.residual_rms):.3g} deg, "
        f"n = {ident.n}, window {ident.window[0]:.3g}-{ident.window[1]:.4g} s\n"
        f"# corr(viscous, friction) = {ident.corr('viscous', 'friction'):+.3f}\n"
    )
    lines = [
        head,
        f"name: {cfg['name']}\n",
        "description: " + desc + "\n",
        f"stiffness: {cfg['stiffness']}\n",
        f"omega0: {_yfloat(cfg['omega0'])}   # rad/s, ± {ident.omega0_std:.3g}\n",
        f"viscous: {_yfloat(cfg['viscous'])}   # lambda, 1/s, ± {ident.viscous_std:.3g}\n",
        f"friction: {_yfloat(cfg['friction'])}   # mu, rad/s^2, ± {ident.friction_std:.3g}\n",
        f"length: {_yfloat(cfg['length'])}   # m, pivot to ball centre\n",
        "barrier:\n",
        f"  enabled: {'true' if b['enabled'] else 'false'}\n",
        f"  clearance: {_yfloat(b['clearance'])}   # m, delta\n",
        f"  restitution: {_yfloat(b['restitution'])}   # r, eq. (6)\n",
        f"  side: {int(b['side'])}\n",
        f"  chatter_velocity: {_yfloat(b['chatter_velocity'])}\n",
        "magnets:\n",
        "  model: none\n",
        f"angles_deg: [{', '.join(_yfloat(a) for a in cfg['angles_deg'])}]\n",
    ]
    text = "".join(lines)
    if yaml.safe_load(text) != cfg:  # pragma: no cover - guard the hand-written layout
        text = head + yaml.safe_dump(cfg, sort_keys=False)
    return text
