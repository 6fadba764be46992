"""The eq. (5)/(6) response of given parameters, and the helpers the fits and checks share."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model.apparatus import BARRIER_SIDE, FRAME_RATE, LENGTH, RESTITUTION
from ..model.exact import solve_exact
from ..model.pendulum import PendulumModel

__all__ = ["model_response", "release_angle", "noisy_simulation"]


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
    restitution: float = RESTITUTION,
    barrier_side: int = BARRIER_SIDE,
    length: float = LENGTH,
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


def _window(t: np.ndarray, y: np.ndarray, window: tuple[float, float]) -> tuple[int, int, np.ndarray, np.ndarray]:
    """The fit window ``(t_start, t_end)`` of a uniform record: ``(i0, i1, tt, yy)``.

    ``tt`` runs from the release to the window end (the model is simulated over it) and
    ``yy`` holds the measured samples inside the window, ``y[i0:i1]`` (at ``tt[i0:]``). The ends are
    widened by 1e-12 s so that a sample exactly on an end is inside.
    """
    i0 = int(np.searchsorted(t, window[0] - 1e-12))
    i1 = int(np.searchsorted(t, window[1] + 1e-12))
    return i0, i1, t[:i1], y[i0:i1]


def release_angle(t: np.ndarray, theta: np.ndarray, omega0: float, offset: float = 0.0, *, fraction: float = 0.1) -> float:
    """Release angle (rad, about the offset) from the first part of a swing.

    Released from rest, θ(t) − offset ≈ θ0 cos(ω0 t) over the first ``fraction`` of a
    period (damping and friction change this by < 1e-4 relative); θ0 by linear least squares.
    """
    t = np.asarray(t, float) - t[0]
    T = 2 * math.pi / omega0
    m = t <= fraction * T
    if m.sum() < 3:  # t is increasing: the first samples
        m[:3] = True
    c = np.cos(omega0 * t[m])
    return float(np.dot(np.asarray(theta)[m] - offset, c) / np.dot(c, c))


_RESPONSE_KEYS = ("omega0", "viscous", "friction", "theta0", "offset", "stiffness")


def _response_of(t: np.ndarray, p: dict[str, Any], **changes: Any) -> np.ndarray:
    """:func:`model_response` of the parameters ``p`` (the keys of eq. 5 it holds), with
    ``changes`` taking precedence (the fitted θ0, the stiffness, the barrier)."""
    kw = {k: p[k] for k in _RESPONSE_KEYS if k in p}
    kw.update(changes)
    return model_response(t, **kw)


def _params_of(params) -> dict[str, Any]:
    if hasattr(params, "stiffness") and hasattr(params, "offset") and hasattr(params, "omega0"):  # Identification
        return {
            "omega0": params.omega0,
            "viscous": params.viscous,
            "friction": params.friction,
            "offset": params.offset,
            "stiffness": params.stiffness,
        }
    if isinstance(params, PendulumModel):
        d = params.params()
        return {"omega0": d["omega0"], "viscous": d["viscous"], "friction": d["friction"], "offset": 0.0,
                "stiffness": d["stiffness"]}
    if isinstance(params, Mapping):
        return {
            "omega0": float(params["omega0"]),
            "viscous": float(params["viscous"]),
            "friction": float(params["friction"]),
            "offset": float(params.get("offset", 0.0)),
            "stiffness": str(params.get("stiffness", "linear")),
        }
    raise TypeError(f"params must be an Identification, a PendulumModel or a mapping, got {type(params).__name__}")


def _inv_normal(J: np.ndarray) -> np.ndarray:
    """(JᵀJ)⁻¹ by SVD (pseudo-inverse on a rank-deficient Jacobian)."""
    _, s, vt = np.linalg.svd(J, full_matrices=False)
    tol = s.max() * max(J.shape) * np.finfo(float).eps if s.size else 0.0
    inv = np.where(s > tol, 1.0 / np.where(s > tol, s, 1.0) ** 2, 0.0)
    return (vt.T * inv) @ vt


def _jacobian(resid, x: np.ndarray, h: np.ndarray, m: int, nonnegative=None) -> np.ndarray:
    """Central finite-difference Jacobian (m × len(x)) of ``resid`` at ``x``, steps ``h``.

    Where ``nonnegative[j]`` is true and the backward step would go below zero, the
    column is a forward difference instead (a damping coefficient at its bound).
    """
    J = np.empty((m, len(x)))
    for j in range(len(x)):
        xp = x.copy()
        xm = x.copy()
        xp[j] += h[j]
        xm[j] -= h[j]
        if nonnegative is not None and nonnegative[j] and xm[j] < 0:
            xm[j] = x[j]
            J[:, j] = (resid(xp) - resid(xm)) / h[j]
        else:
            J[:, j] = (resid(xp) - resid(xm)) / (2 * h[j])
    return J


def _covariance(J: np.ndarray, r: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares ``(ss, cov, sd)`` at the optimum: the residual sum of squares, the
    parameter covariance s² (JᵀJ)⁻¹ with s² = ss / (n − p), and the standard deviations."""
    n, p = J.shape
    ss = float(r @ r)
    cov = ss / max(n - p, 1) * _inv_normal(J)
    sd = np.sqrt(np.clip(np.diag(cov), 0, None))
    return ss, cov, sd


def noisy_simulation(case: Any, theta0_deg: float, *, duration: float, noise_deg: float, seed: int,
                     rate: float = FRAME_RATE, differentiate: bool = True):
    """A simulated record as a camera would measure it: white angle noise, no exact events.

    θ gets ``noise_deg`` rms Gaussian noise (seeded); with ``differentiate`` θ' and θ'' are
    recomputed from it by the measurement chain (:func:`tbexp.signal.velocity_acceleration`).
    Events and energies are dropped (a measurement has none); ``noise_deg = 0`` returns the
    exact simulation.
    """
    from ..model.simulate import simulate
    from ..signal import velocity_acceleration

    rec = simulate(case, theta0_deg, duration=duration, rate=rate)
    if noise_deg <= 0:
        return rec
    rng = np.random.default_rng(seed)
    th = rec.theta + rng.normal(0.0, math.radians(noise_deg), rec.theta.shape)
    changes: dict[str, Any] = {"theta": th}
    if differentiate:
        changes["omega"], changes["alpha"] = velocity_acceleration(rec.t, th)
    return rec.replace(**changes, events=(), energies=None,
                       meta={"source": "simulated+noise", "noise_deg": noise_deg, "seed": seed})
