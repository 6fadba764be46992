"""r (and the barrier angle) by least squares of the full response with the exact solver (eq. 5, 6)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from ..model.apparatus import BARRIER_SIDE, LENGTH
from .response import _covariance, _jacobian, _params_of, _response_of, _uniform, _window, release_angle
from .restitution import Restitution, restitution_from_impacts

__all__ = ["RestitutionFit", "fit_restitution"]


@dataclass(frozen=True, eq=False)
class RestitutionFit:
    """r (and θc) by least squares of the full response (cross-check of :class:`Restitution`).

    Attributes
    ----------
    restitution, restitution_std : float
        r and its standard uncertainty, cov = s² (JᵀJ)⁻¹.
    barrier_angle, barrier_angle_std : float
        θc (rad, signed) and its uncertainty (0 when held fixed).
    clearance : float
        δ = L sin|θc| (m) for the case config.
    theta0 : float
        Fitted release angle (rad).
    names : tuple of str
        The fitted parameters.
    correlation : numpy.ndarray
        Their correlation matrix.
    r2, residual_rms : float
        Fit quality on θ(t): R² and the RMS residual (rad).
    n : int
        Samples fitted.
    window : tuple of (float, float)
        The fitted span (s).
    """

    restitution: float
    restitution_std: float
    barrier_angle: float
    barrier_angle_std: float
    clearance: float
    theta0: float
    names: tuple[str, ...]
    correlation: np.ndarray
    r2: float
    residual_rms: float
    n: int
    window: tuple[float, float]


def _estimated(est: Restitution | None) -> Restitution:
    """The impact-by-impact estimate, made whenever one of its numbers is needed."""
    if est is None:  # pragma: no cover - fit_restitution makes it whenever it leaves a number out
        raise RuntimeError("fit_restitution: no impact estimate was made")
    return est


def fit_restitution(
    record,
    params,
    *,
    restitution: float | None = None,
    barrier_angle: float | None = None,
    fit_barrier: bool = True,
    length: float = LENGTH,
    side: int = BARRIER_SIDE,
    window: tuple[float, float] | None = None,
    rel_step: float = 1e-6,
) -> RestitutionFit:
    """r (and the barrier angle) by least squares of the full response θ(t) (cross-check).

    ω0, λ, μ (and the offset) are held at ``params``; r, θc (unless ``fit_barrier`` is
    False) and θ0 are fitted with the exact solver (eq. 5 with the eq. 6 barrier).

    Parameters
    ----------
    record : Record
        Measured Case 2 record.
    params : Identification, PendulumModel or mapping
        Identified Case 1 parameters (:class:`Identification`, model or mapping).
    restitution, barrier_angle : float or None
        Starting values; default from :func:`restitution_from_impacts`.
    fit_barrier : bool
        Fit θc too (else held at ``barrier_angle``).
    length : float
        L (m) converting θc to the clearance δ = L sin|θc| of the model.
    side : int
        Barrier side.
    window : tuple of (float, float) or None
        (t_start, t_end) of the fit (s); default from the release to three periods after
        the last detected impact.
    rel_step : float
        Relative central finite-difference step of the Jacobian.

    Returns
    -------
    RestitutionFit

    References
    ----------
    Paper eq. (5), (6), appendix A4.
    """
    p = _params_of(params)
    t, y = _uniform(record)
    est = None
    if restitution is None or barrier_angle is None or window is None:
        est = restitution_from_impacts(record, barrier_angle=barrier_angle, params=params, side=side)
    r0 = float(restitution) if restitution is not None else _estimated(est).mean
    thc0 = float(barrier_angle) if barrier_angle is not None else _estimated(est).barrier_angle
    if thc0 * side <= 0:
        raise ValueError(f"barrier angle {thc0!r} rad is not on the barrier side {side}")
    if window is None:
        t1 = min(float(t[-1]), _estimated(est).impacts[-1].time + 3 * 2 * math.pi / p["omega0"])
        window = (0.0, t1)
    i0, i1, tt, yy = _window(t, y, window)
    th0 = release_angle(t, y, p["omega0"], p["offset"])
    names = ["restitution", "barrier_angle", "theta0"] if fit_barrier else ["restitution", "theta0"]

    def unpack(x):
        d = dict(zip(names, x, strict=True))
        d.setdefault("barrier_angle", thc0)
        return d

    def resid(x):
        d = unpack(x)
        thc = d["barrier_angle"]
        th = _response_of(
            tt,
            p,
            theta0=d["theta0"],
            clearance=length * math.sin(abs(thc)),
            restitution=min(max(d["restitution"], 0.0), 1.0),
            barrier_side=side,
            length=length,
        )
        return th[i0:] - yy

    x0 = np.array([{"restitution": r0, "barrier_angle": thc0, "theta0": th0}[k] for k in names])
    h = rel_step * np.array([1.0, abs(thc0), abs(th0)])[: len(names)] if fit_barrier else rel_step * np.array([1.0, abs(th0)])

    def jac(x):
        return _jacobian(resid, x, h, len(yy))

    lo = np.array([0.0 if k == "restitution" else -np.inf for k in names])
    hi = np.array([1.0 if k == "restitution" else np.inf for k in names])
    if fit_barrier:
        k = names.index("barrier_angle")
        if side < 0:
            hi[k] = -1e-6
        else:
            lo[k] = 1e-6
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sol = optimize.least_squares(resid, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale=np.abs(x0) + 1e-3, max_nfev=100)
    J = jac(sol.x)
    r = sol.fun
    n = J.shape[0]
    ss, cov, sd = _covariance(J, r)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(np.outer(sd, sd) > 0, cov / np.outer(sd, sd), 0.0)
    np.fill_diagonal(corr, 1.0)
    d = unpack(sol.x)
    sdd = dict(zip(names, sd, strict=True))
    sstot = float(np.sum((yy - yy.mean()) ** 2))
    return RestitutionFit(
        restitution=float(d["restitution"]),
        restitution_std=float(sdd["restitution"]),
        barrier_angle=float(d["barrier_angle"]),
        barrier_angle_std=float(sdd.get("barrier_angle", 0.0)),
        clearance=float(length * math.sin(abs(d["barrier_angle"]))),
        theta0=float(d["theta0"]),
        names=tuple(names),
        correlation=corr,
        r2=1.0 - ss / sstot,
        residual_rms=math.sqrt(ss / n),
        n=int(n),
        window=(float(t[i0]), float(t[i1 - 1])),
    )
