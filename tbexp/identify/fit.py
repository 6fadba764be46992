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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from ..model.pendulum import PendulumModel
from .guess import InitialGuess, initial_guess
from .response import _covariance, _jacobian, _response_of, _uniform, _window

__all__ = ["Identification", "identify"]


@dataclass(frozen=True, eq=False)
class Identification:
    """Identified parameters of eq. (5) with their standard uncertainties.

    Attributes
    ----------
    omega0, viscous, friction : float
        ω0 (rad/s), λ (1/s), μ (rad/s²).
    offset : float
        Constant angle offset of the measurement (rad; 0 and not fitted unless ``fit_offset``).
    theta0 : float
        Release angle about the offset (rad).
    omega0_std, viscous_std, friction_std, offset_std, theta0_std : float
        Standard uncertainties from the Jacobian at the solution, cov = s² (JᵀJ)⁻¹ with
        s² = SS_res / (n − p). They assume white, uncorrelated residuals (see
        ``residual_autocorr``); 0 for a parameter that was held fixed.
    names : tuple of str
        The fitted parameters, in the order of ``covariance`` and ``correlation``.
    covariance, correlation : numpy.ndarray
        p × p matrices of the fitted parameters.
    r2 : float
        Coefficient of determination of θ(t) in the fit window, 1 − SS_res/SS_tot.
    residual_rms : float
        rms of the residual θ_measured − θ_model (rad).
    n : int
        Number of samples in the fit.
    window : tuple of (float, float)
        (t_start, t_end) of the fit (s).
    residual_autocorr : float
        Lag-1 autocorrelation of the residuals (≈ 0 for white noise; near 1 means model
        error dominates and the uncertainties are too small).
    initial : InitialGuess
        The :class:`InitialGuess` used.
    stiffness : str
        ``"linear"`` (eq. 5) or ``"sin"``.
    nfev : int
        Residual evaluations of :func:`scipy.optimize.least_squares`.
    success : bool
        Its convergence flag.
    message : str
        Its reason for stopping.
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
    record : Record
        A :class:`tbexp.record.Record` (or anything with uniform ``t`` and ``theta``),
        starting at the release from rest.
    theta0 : float or None
        Release angle (rad) about the offset; ``None`` (default): fitted, starting from the
        first samples.
    fit_offset : bool
        Also fit a constant angle offset of the measurement (rest point not exactly at 0).
    model : str
        ``"linear"`` (eq. 5, exact solver, fast) or ``"sin"`` (ω0² sin θ, event-driven
        DOP853; orders of magnitude slower).
    window : tuple of (float, float) or None
        (t_start, t_end) of the fit (s). Default: from the release until the half-swing
        amplitude falls below max(4 μ/ω0², 10 noise levels), so the friction sticking
        (where the response is not smooth in the parameters: the number of swings before
        sticking is an integer) lies outside the fit.
    rel_step : float
        Relative step of the central finite differences of the Jacobian. The exact solver
        is accurate to machine precision, so 1e-6 keeps round-off (~1e-10) and truncation
        (~1e-12) far below the noise; the window keeps the steps away from the stick event.
    max_nfev : int
        Limit of model evaluations of :func:`scipy.optimize.least_squares`.
    initial : mapping of str to float or None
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

    Examples
    --------
    >>> import tbexp
    >>> fit = identify(tbexp.simulate("case1", 10.0, duration=60.0))  # Case 1: the values above
    >>> round(fit.omega0, 4), round(fit.viscous, 4), round(fit.friction, 4)
    (2.8247, 0.0056, 0.0056)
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

    i0, i1, tt, yy = _window(t, y, guess.window)  # simulate from the release to the window end
    if len(yy) <= len(names) + 2:
        raise ValueError(f"fit window {guess.window} holds too few samples ({len(yy)})")

    def unpack(x):
        p = dict(fixed)
        p.update(zip(names, x, strict=True))
        return p

    def resid(x):
        p = unpack(x)
        return _response_of(tt, p, stiffness=model)[i0:] - yy

    x0 = np.array([start[k] for k in names], float)
    scale = np.array([max(abs(v), s) for v, s in zip(x0, _scales(names, guess), strict=True)])
    h = rel_step * scale

    nonnegative = [k in ("viscous", "friction") for k in names]

    def jac(x):
        return _jacobian(resid, x, h, len(yy), nonnegative)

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
    n = J.shape[0]
    ss, cov, sd = _covariance(J, r)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    sstot = float(np.sum((yy - yy.mean()) ** 2))
    r2 = 1.0 - ss / sstot if sstot > 0 else float("nan")
    ac = float(np.corrcoef(r[:-1], r[1:])[0, 1]) if n > 3 and np.std(r) > 0 else 0.0
    vals = unpack(x)
    stds = dict.fromkeys(_ORDER, 0.0)
    stds.update({k: float(s) for k, s in zip(names, sd, strict=True)})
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
