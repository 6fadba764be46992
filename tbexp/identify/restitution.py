"""Coefficient of restitution r of the barrier impacts (paper eq. 6) from a measured record.

Each impact is instantaneous, θ'⁺ = −r θ'⁻ (eq. 6). A measured record has no exact events,
so impacts are detected from the signal and the velocities just before and after are
estimated from the smooth motion on each side:

1. θ' and θ'' from the measurement chain (appendix A3: 10 Hz, 3rd-order Butterworth);
   an impact is a spike of the impulsive acceleration θ'' + ω0² θ (the smooth part of
   eq. 5 leaves only λθ' + μ sgn θ' ≈ 0.01 rad/s², the impact leaves (1 + r)|θ'⁻| smeared over
   the filter's ~0.05 s), on the side of the barrier.
2. The Butterworth smears the velocity jump, so v⁻ and v⁺ are *not* read from the filtered
   velocity. Between events eq. (5) is a damped oscillation about a fixed centre, so on each
   side of the impact the raw angle samples outside a guard window are fitted by
   θ(τ) = c + p cos ω0τ + q sin ω0τ (damping changes the amplitude by < 0.1 % over the
   window) and extrapolated to the impact: to the barrier angle if known, else to the
   intersection of the two sides (which also estimates the barrier angle).
3. r = −v⁺/v⁻ per impact, with its uncertainty from the two side fits; the mean, the spread
   and an inverse-variance weighted mean over the impacts.

:func:`fit_restitution` cross-checks r (and the barrier angle) by least squares of the full
response with the exact solver.

References
----------
Paper eq. (5), eq. (6) (θ'⁺ = −r θ'⁻, r ≈ 0.6 measured), appendix A3 (filtering), A4.
"""


from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, signal

from ..model.apparatus import BARRIER_SIDE
from ..signal import velocity_acceleration
from ..signal._fitting import lowpass, noise_level, spectral_peak, turning_points
from .response import _params_of, _uniform

__all__ = ["Impact", "Restitution", "restitution_from_impacts", "detect_impacts"]


@dataclass(frozen=True)
class Impact:
    """One detected impact.

    Attributes
    ----------
    time : float
        Impact time (s), from the extrapolated smooth motion on both sides.
    theta : float
        Angle of the impact (rad): the barrier angle seen by this impact.
    omega_before, omega_after : float
        θ'⁻ and θ'⁺ (rad/s) extrapolated to the impact.
    restitution, restitution_std : float
        r = −θ'⁺/θ'⁻ and its standard uncertainty from the side fits.
    spike : float
        Peak impulsive acceleration θ'' + ω0²θ of the detection (rad/s²).
    """

    time: float
    theta: float
    omega_before: float
    omega_after: float
    restitution: float
    restitution_std: float
    spike: float


@dataclass(frozen=True, eq=False)
class Restitution:
    """The restitution coefficient of a record's impacts (eq. 6).

    Attributes
    ----------
    impacts : tuple of Impact
        The per-impact estimates, in time order.
    mean, std : float
        Plain mean and spread (sample standard deviation) of r over the impacts.
    weighted, weighted_std : float
        Inverse-variance weighted mean of r and its standard error (grazing impacts with
        small θ'⁻ weigh little).
    barrier_angle, barrier_angle_std : float
        Barrier angle θc (rad; given, or the mean of the impact angles) and the spread of
        the impact angles.
    omega0 : float
        Frequency of the side fits (rad/s).
    noise : float
        Estimated rms noise of θ (rad).
    """

    impacts: tuple[Impact, ...]
    mean: float
    std: float
    weighted: float
    weighted_std: float
    barrier_angle: float
    barrier_angle_std: float
    omega0: float
    noise: float

    @property
    def r(self) -> float:
        """The mean r over the impacts (the paper's "r ≈ 0.6")."""
        return self.mean

    @property
    def values(self) -> np.ndarray:
        """r per impact."""
        return np.array([i.restitution for i in self.impacts])


def _side_fit(tau, y, omega):
    """LS fit y = c + p cos ωτ + q sin ωτ; returns coefficients and covariance factor (XᵀX)⁻¹."""
    X = np.column_stack([np.ones_like(tau), np.cos(omega * tau), np.sin(omega * tau)])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    return coef, np.linalg.inv(X.T @ X), res


def _val(coef, omega, tau):
    c, p, q = coef
    return c + p * math.cos(omega * tau) + q * math.sin(omega * tau)


def _vel(coef, omega, tau):
    _, p, q = coef
    return omega * (-p * math.sin(omega * tau) + q * math.cos(omega * tau))


def _vel_grad(omega, tau):
    return np.array([0.0, -omega * math.sin(omega * tau), omega * math.cos(omega * tau)])


def detect_impacts(
    t,
    theta,
    omega0: float,
    *,
    side: int = BARRIER_SIDE,
    threshold: float | None = None,
    cutoff: float = 10.0,
    min_separation: float = 0.4,
) -> tuple[np.ndarray, np.ndarray]:
    """Times of impact candidates: spikes of the impulsive acceleration θ'' + ω0² θ.

    Parameters
    ----------
    t, theta:
        Uniform time (s) and measured angle (rad).
    omega0:
        Natural frequency (rad/s) removing the smooth restoring acceleration.
    side:
        Barrier side (−1: the block on the negative side, docs/physics.md §1).
    threshold:
        Spike height (rad/s²); default 8 robust standard deviations of the signal.
    cutoff:
        Butterworth cut-off (Hz) of the measurement chain (appendix A3).

    Returns
    -------
    times, heights : ndarray
    """
    t = np.asarray(t, float)
    y = np.asarray(theta, float)
    dt = float(t[1] - t[0])
    _, alpha = velocity_acceleration(t, y, cutoff=cutoff, order=3)
    f = alpha + omega0**2 * lowpass(y, dt, cutoff, 3)
    g = -side * f  # an impact reverses θ' away from the barrier: a spike of this sign
    if threshold is None:
        mad = np.median(np.abs(g - np.median(g)))
        threshold = 8.0 * 1.4826 * mad
    idx, props = signal.find_peaks(g, height=threshold, distance=max(1, int(min_separation / dt)))
    # an impact is at the local extreme angle on the barrier side, away from the record's
    # ends (where differentiation and filtering have edge effects)
    edge = max(1, int(round(0.25 / dt)))
    half = max(1, int(round(0.2 / dt)))
    sigma = noise_level(y)
    keep = []
    for i in idx:
        if i < edge or i > len(y) - 1 - edge:
            continue
        loc = side * y[max(0, i - half) : i + half + 1]
        if side * y[i] > 0 and side * y[i] >= loc.max() - 5 * sigma - 0.05 * abs(y[i]):
            keep.append(i)
    heights = g[keep]
    return t[keep], heights


def restitution_from_impacts(
    record,
    *,
    barrier_angle: float | None = None,
    params=None,
    side: int = BARRIER_SIDE,
    guard: float = 0.03,
    window: float = 0.45,
    cutoff: float = 10.0,
    threshold: float | None = None,
) -> Restitution:
    """r per impact from a measured Case 2 record (eq. 6), with mean and spread.

    Parameters
    ----------
    record : Record
        Measured record (uniform ``t``, ``theta``); no exact events are used.
    barrier_angle : float or None
        Barrier angle θc (rad, signed). Default: estimated as the mean angle where the two
        sides' smooth motions meet; then the velocities are taken where each side reaches it.
    params : Identification, PendulumModel, mapping or None
        Identified parameters (:class:`~tbexp.identify.fit.Identification`, model or mapping)
        for ω0 and the offset; default: ω0 from the spectrum of the motion after the last
        impact.
    side : int
        −1 (block on the negative side) or +1.
    guard : float
        Half-width (s) around the impact excluded from the side fits (tracking blur, and the
        exact kink location being unknown to ±1 sample).
    window : float
        Length (s) of the raw-θ span fitted on each side (clipped to the half swing).
    cutoff : float
        Butterworth cut-off (Hz) of the detection signal (appendix A3).
    threshold : float or None
        Detection spike height (rad/s²); see :func:`detect_impacts`.

    Returns
    -------
    Restitution
        r of every impact, their mean, spread and weighted mean, and the barrier angle.

    Raises
    ------
    ValueError
        When no impact is found.

    References
    ----------
    Paper eq. (6), appendix A4 ("r ≈ 0.6").
    """
    if side not in (-1, 1):
        raise ValueError(f"side must be -1 or +1, got {side!r}")
    t, y = _uniform(record)
    dt = float(t[1] - t[0])
    sigma = noise_level(y)
    offset = 0.0
    if params is not None:
        p = _params_of(params)
        w = float(p["omega0"])
        offset = float(p["offset"])
    else:
        w = None
    y = y - offset
    if w is None:
        w = _smooth_frequency(t, y, sigma, side=side, threshold=threshold, cutoff=cutoff)
    times, heights = detect_impacts(t, y, w, side=side, threshold=threshold, cutoff=cutoff)
    if len(times) == 0:
        raise ValueError(
            "no impact found in the record: no spike of the impulsive acceleration on the "
            f"barrier side (side = {side}); is it a Case 2 record released toward the barrier?"
        )
    # half-swing limits: velocity zeros from the turning points (smooth motion only)
    nwin = max(3, int(round(window / dt)))
    ng = max(1, int(round(guard / dt)))
    quarter = 0.5 * math.pi / w  # the side fits stay well inside a half swing

    first = []
    for tm, hgt in zip(times, heights, strict=True):
        i = int(round(tm / dt))
        nw = min(nwin, int(0.9 * quarter / dt))
        lo = slice(max(0, i - ng - nw), max(0, i - ng))
        hi = slice(min(len(t), i + ng + 1), min(len(t), i + ng + 1 + nw))
        if lo.stop - lo.start < 5 or hi.stop - hi.start < 5:
            continue
        cl, Cl, rl = _side_fit(t[lo] - tm, y[lo], w)
        cr, Cr, rr = _side_fit(t[hi] - tm, y[hi], w)
        s2 = (rl @ rl + rr @ rr) / max(len(rl) + len(rr) - 6, 1)
        # intersection of the two sides near the spike (the kink)
        def f(tau, cl=cl, cr=cr):
            return _val(cl, w, tau) - _val(cr, w, tau)

        a, b = -(ng + 2) * dt - guard, (ng + 2) * dt + guard
        tau_x = optimize.brentq(f, a, b, xtol=1e-12) if f(a) * f(b) < 0 else 0.0
        first.append((tm, hgt, cl, Cl, cr, Cr, s2, tau_x))
    if not first:
        raise ValueError("impacts found but too close to the record's ends to fit both sides")

    angles = np.array([_val(cl, w, tx) for (_, _, cl, _, _, _, _, tx) in first])
    if barrier_angle is None:
        thc = float(np.mean(angles))
        thc_sd = float(np.std(angles, ddof=1)) if len(angles) > 1 else 0.0
        given = False
    else:
        thc = float(barrier_angle) - offset
        thc_sd = 0.0
        given = True

    impacts = []
    for (tm, hgt, cl, Cl, cr, Cr, s2, tx), ang in zip(first, angles, strict=True):
        # each side's crossing of the barrier angle (fallback: the intersection)
        tl = _crossing(cl, w, thc, tx, -1, quarter)
        tr = _crossing(cr, w, thc, tx, +1, quarter)
        vm = _vel(cl, w, tl)
        vp = _vel(cr, w, tr)
        gl, gr = _vel_grad(w, tl), _vel_grad(w, tr)
        var_m = s2 * gl @ Cl @ gl
        var_p = s2 * gr @ Cr @ gr
        if vm == 0 or vm * side < 0 or vp * side > 0:
            continue  # not an impact reversal
        r = -vp / vm
        r_sd = abs(r) * math.sqrt(var_p / vp**2 + var_m / vm**2)
        impacts.append(
            Impact(
                time=float(tm + 0.5 * (tl + tr)),
                theta=float((thc if given else ang) + offset),
                omega_before=float(vm),
                omega_after=float(vp),
                restitution=float(r),
                restitution_std=float(r_sd),
                spike=float(hgt),
            )
        )
    if not impacts:
        raise ValueError("no impact with a velocity reversal at the barrier was found")
    rs = np.array([i.restitution for i in impacts])
    sds = np.array([max(i.restitution_std, 1e-12) for i in impacts])
    wts = 1.0 / sds**2
    return Restitution(
        impacts=tuple(impacts),
        mean=float(rs.mean()),
        std=float(rs.std(ddof=1)) if len(rs) > 1 else float("nan"),
        weighted=float(np.sum(wts * rs) / np.sum(wts)),
        weighted_std=float(1.0 / math.sqrt(np.sum(wts))),
        barrier_angle=float(thc + offset),
        barrier_angle_std=thc_sd,
        omega0=float(w),
        noise=sigma,
    )


def _smooth_frequency(t, y, sigma, *, side, threshold, cutoff) -> float:
    """ω0 of the smooth motion after the last impact.

    Each half swing of eq. (5) lasts π/ω_d exactly (friction shifts the centre, not the
    period), so the mean spacing of the turning points after the impacts gives ω_d ≈ ω0;
    fallback: the spectrum peak of the oscillating part.
    """
    floor = max(10.0 * sigma, 1e-9)
    tp_t, _ = turning_points(t, y, min_prominence=floor)
    if len(tp_t) < 2:
        raise ValueError("record shows no oscillation above the noise: cannot estimate ω0")
    t_end = tp_t[-1]
    osc = t <= t_end
    w = spectral_peak(t[osc], y[osc])
    # twice: a better ω0 removes the restoring acceleration better and finds weak impacts
    for _ in range(2):
        cand, _ = detect_impacts(t, y, w, side=side, threshold=threshold, cutoff=cutoff)
        t_last = cand[-1] if len(cand) else 0.0
        # each half swing of eq. (5) lasts exactly π/ω_d: turning points a period after the
        # last impact (the last one is dropped: at the sticking the curve is not symmetric)
        after = tp_t[tp_t > t_last + 2 * math.pi / w][:-1]
        if len(after) >= 4:
            w = float(math.pi / np.polyfit(np.arange(len(after)), after, 1)[0])
            continue
        m = (t > t_last + 0.5) & osc
        if m.sum() * (t[1] - t[0]) >= 4 * 2 * math.pi / w:
            w = spectral_peak(t[m], y[m])
    return w


def _crossing(coef, w, level, tau_guess, direction, quarter):
    """τ where a side's smooth motion reaches ``level`` nearest ``tau_guess``."""
    f = lambda tau: _val(coef, w, tau) - level  # noqa: E731
    span = 0.5 * quarter
    grid = np.linspace(tau_guess - span, tau_guess + span, 201)
    vals = np.array([f(x) for x in grid])
    sc = np.nonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    if sc.size == 0:
        return tau_guess  # grazing: the side never reaches the level, take the kink
    roots = [optimize.brentq(f, grid[k], grid[k + 1], xtol=1e-13) for k in sc]
    return min(roots, key=lambda r: abs(r - tau_guess))
