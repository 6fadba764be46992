"""Force terms of the reduced-order pendulum model, each its own small object.

All coefficients are normalised by the moment of inertia I (paper eq. 5), so a
"torque" here is an angular acceleration (rad/s²) and a "potential" an energy per
unit inertia (J kg⁻¹ m⁻² = rad²/s²).

Sign convention (docs/physics.md §5): θ is measured from the vertical, positive toward
the release side; the barrier and the magnets sit on the negative side.

Conservative terms provide ``potential(theta)`` and ``torque(theta) = -dV/dθ``
(vectorised over numpy arrays). Dissipative terms are data: the solvers treat them
exactly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeAlias

import numpy as np

from .apparatus import MAGNET_ARM

#: an angle θ (rad) or an array of them; a force term's value has the same shape
Angles: TypeAlias = "float | np.ndarray"

__all__ = [
    "LinearStiffness",
    "PendulumStiffness",
    "ViscousDamping",
    "CoulombFriction",
    "DipoleMagnets",
    "InverseCubeMagnets",
    "GaussianHill",
]


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    return value


def _non_negative(name: str, value: float) -> float:
    value = _finite(name, value)
    if value < 0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return value


def _choice(name: str, value: Any, options: tuple) -> Any:
    """``value`` if it is one of ``options``, else a ValueError naming them."""
    if value not in options:
        raise ValueError(f"{name} must be {' or '.join(repr(o) for o in options)}, got {value!r}")
    return value


def _integer(name: str, value: Any, minimum: int = 1) -> int:
    """``value`` as an int if it is an integer ≥ ``minimum``, else a ValueError."""
    if int(value) != value or value < minimum:
        what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return int(value)


_CHECKS = {"finite": _finite, "positive": _positive, "non_negative": _non_negative}


def _check_fields(obj: Any, prefix: str = "", **kinds: tuple[str, ...]) -> None:
    """Check fields of ``obj`` by kind (``finite``, ``positive``, ``non_negative``): a ValueError
    naming ``prefix + field`` for the first that fails, e.g.
    ``_check_fields(self, "magnets.", finite=("strength",), positive=("height", "length"))``."""
    for kind, names in kinds.items():
        for name in names:
            _CHECKS[kind](prefix + name, getattr(obj, name))


@dataclass(frozen=True)
class _Restoring:
    """A restoring term with natural frequency ``omega0``, validated."""

    omega0: float

    def __post_init__(self) -> None:
        _positive("omega0", self.omega0)


@dataclass(frozen=True)
class LinearStiffness(_Restoring):
    """Linear restoring term ω0² θ (the paper's model, eq. 5).

    Parameters
    ----------
    omega0 : float
        Natural angular frequency ω0 (rad/s, > 0).
    """

    def potential(self, theta: Angles) -> Angles:
        return 0.5 * self.omega0**2 * np.square(theta)

    def torque(self, theta: Angles) -> Angles:
        return -(self.omega0**2) * theta

    def stiffness(self, theta: Angles) -> Angles:
        """d(−torque)/dθ."""
        return self.omega0**2 + 0.0 * np.asarray(theta)


@dataclass(frozen=True)
class PendulumStiffness(_Restoring):
    """Full pendulum restoring term ω0² sin θ.

    Parameters
    ----------
    omega0 : float
        Small-angle natural angular frequency ω0 = √(g/L_eff) (rad/s, > 0).
    """

    def potential(self, theta: Angles) -> Angles:
        # 1 - cos θ = 2 sin²(θ/2), accurate for small angles
        return 2.0 * self.omega0**2 * np.square(np.sin(0.5 * np.asarray(theta)))

    def torque(self, theta: Angles) -> Angles:
        return -(self.omega0**2) * np.sin(theta)

    def stiffness(self, theta: Angles) -> Angles:
        return self.omega0**2 * np.cos(theta)


@dataclass(frozen=True)
class ViscousDamping:
    """Viscous term λ θ' (1/s).

    Parameters
    ----------
    coefficient : float
        λ (1/s, ≥ 0).
    """

    coefficient: float

    def __post_init__(self) -> None:
        _non_negative("viscous", self.coefficient)


@dataclass(frozen=True)
class CoulombFriction:
    """Coulomb friction μ sgn(θ') (rad/s²); sticks when the static torque is within ±μ.

    Parameters
    ----------
    coefficient : float
        μ (rad/s², ≥ 0).
    """

    coefficient: float

    def __post_init__(self) -> None:
        _non_negative("friction", self.coefficient)


@dataclass(frozen=True)
class DipoleMagnets:
    """Repulsive point-dipole magnets (docs/physics.md §5), one ball magnet and ``stacks`` fixed ones.

    The ball magnet sits at P = arm·(sin θ, −cos θ, 0); the fixed stacks at
    S = (−offset, −arm − vertical, z) with z = ±lateral (two stacks) or 0 (one stack).
    The energy per stack (per unit inertia) is

        U = C [ (m̂b·m̂s) r² − 3 (m̂b·r)(m̂s·r) ] / r⁵,   r = P − S.

    Parameters
    ----------
    strength : float
        C = μ0 |mb| |ms| / (4π I) per stack (m³/s²). Positive for the repulsive
        side-by-side arrangement with parallel moments.
    offset : float
        s_m, horizontal distance (m) from the ball magnet's rest position toward the barrier.
    lateral : float
        h, lateral half-distance (m) between the two stacks (3 in apart → 0.0381 m).
    vertical : float
        dy, vertical offset (m) of the stacks below the ball magnet's rest height.
    arm : float
        Lm, pivot-to-ball-magnet distance (m).
    stacks : int
        1 (in the plane of motion, z = 0) or 2 (at z = ±lateral).
    ball_moment : str
        ``"vertical"``: the ball magnet's moment stays vertical; ``"radial"``: it turns
        with the rod (along P/|P|, down the rod away from the pivot: vertical at rest).
    """

    strength: float = 3.702e-7
    offset: float = 0.024
    lateral: float = 0.0381
    vertical: float = 0.0
    arm: float = MAGNET_ARM
    stacks: int = 2
    ball_moment: str = "vertical"

    def __post_init__(self) -> None:
        _check_fields(self, "magnets.", finite=("strength", "offset", "vertical"), non_negative=("lateral",),
                      positive=("arm",))
        _choice("magnets.stacks", self.stacks, (1, 2))
        _choice("magnets.ball_moment", self.ball_moment, ("vertical", "radial"))
        if self.stacks == 1 and self.lateral == 0 and self.vertical == 0:
            raise ValueError("magnets: one stack with lateral = vertical = 0 is singular at its position")

    def _energy_and_derivative(self, s: Angles, c: Angles) -> tuple[Angles, Angles]:
        """U(θ) and dU/dθ from sin θ and cos θ (works on floats and arrays)."""
        L = self.arm
        px, py = L * s, -L * c
        dpx, dpy = L * c, L * s
        mbx: Angles
        mby: Angles
        dmbx: Angles
        dmby: Angles
        if self.ball_moment == "vertical":
            mbx, mby, dmbx, dmby = 0.0, -1.0, 0.0, 0.0
        else:
            mbx, mby, dmbx, dmby = s, -c, c, s
        # fixed moment: vertical, parallel to the ball's at rest
        msy = -1.0
        sx = -self.offset
        sy = -L - self.vertical
        rx, ry = px - sx, py - sy
        z = self.lateral if self.stacks == 2 else 0.0
        q = rx * rx + ry * ry + z * z
        a = mby * msy  # m̂b·m̂s (m̂s has no x or z part)
        da = dmby * msy
        b = mbx * rx + mby * ry  # m̂b·r  (m̂b has no z part)
        db = dmbx * rx + dmby * ry + mbx * dpx + mby * dpy
        cc = msy * ry  # m̂s·r
        dcc = msy * dpy
        dq = 2.0 * (rx * dpx + ry * dpy)
        num = a * q - 3.0 * b * cc
        dnum = da * q + a * dq - 3.0 * (db * cc + b * dcc)
        q52 = q**2.5
        U = self.stacks * self.strength * num / q52
        dU = self.stacks * self.strength * (dnum / q52 - 2.5 * num * dq / (q52 * q))
        return U, dU

    def potential(self, theta: Angles) -> Angles:
        U, _ = self._energy_and_derivative(np.sin(theta), np.cos(theta))
        return U

    def torque(self, theta: Angles) -> Angles:
        _, dU = self._energy_and_derivative(np.sin(theta), np.cos(theta))
        return -dU

    def torque_scalar(self, theta: float) -> float:
        """Fast path for the ODE right-hand side."""
        _, dU = self._energy_and_derivative(math.sin(theta), math.cos(theta))
        return -float(dU)

    def torque_function(self) -> Callable[[float], float]:
        """A scalar θ ↦ torque closure with the constants folded in (the ODE's hot path).

        For the default vertical moments the dipole formula reduces to
        num = q − 3 r_y², dnum/dθ = q' − 6 r_y r_y', with r_y' = L sin θ; otherwise this
        falls back to :meth:`torque_scalar`.
        """
        if self.ball_moment != "vertical":
            return self.torque_scalar
        L = self.arm
        k = self.stacks * self.strength
        off = self.offset
        ly = L + self.vertical
        z2 = (self.lateral if self.stacks == 2 else 0.0) ** 2
        sin, cos, sqrt = math.sin, math.cos, math.sqrt

        def torque(theta: float) -> float:
            s = sin(theta)
            c = cos(theta)
            rx = L * s + off
            ry = ly - L * c
            dpx = L * c
            dpy = L * s
            q = rx * rx + ry * ry + z2
            dq = 2.0 * (rx * dpx + ry * dpy)
            num = q - 3.0 * ry * ry
            dnum = dq - 6.0 * ry * dpy
            q52 = q * q * sqrt(q)
            return -k * (dnum - 2.5 * num * dq / q) / q52

        return torque


@dataclass(frozen=True)
class InverseCubeMagnets:
    """Dipole-like repulsive potential in the ball's horizontal position (docs/physics.md §1).

    V_m(x) = strength / ((x − position)² + height²)^(3/2),  x = length · sin θ.

    Parameters
    ----------
    strength : float
        Strength (m³ rad²/s², the potential's scale times height³).
    position : float
        Horizontal position of the fixed magnets (m).
    height : float
        Their distance from the ball's path (m, > 0).
    length : float
        Pivot-to-ball distance (m, > 0).
    """

    strength: float
    position: float
    height: float
    length: float

    def __post_init__(self) -> None:
        _check_fields(self, "magnets.", finite=("strength", "position"), positive=("height", "length"))

    def potential(self, theta: Angles) -> Angles:
        x = self.length * np.sin(theta)
        return self.strength / ((x - self.position) ** 2 + self.height**2) ** 1.5

    def torque(self, theta: Angles) -> Angles:
        x = self.length * np.sin(theta)
        d = x - self.position
        dVdx = -3.0 * self.strength * d / (d * d + self.height**2) ** 2.5
        return -dVdx * self.length * np.cos(theta)

    def torque_scalar(self, theta: float) -> float:
        x = self.length * math.sin(theta)
        d = x - self.position
        dVdx = -3.0 * self.strength * d / (d * d + self.height**2) ** 2.5
        return -dVdx * self.length * math.cos(theta)


@dataclass(frozen=True)
class GaussianHill:
    """A Gaussian potential hill in θ: V(θ) = height · exp(−(θ − centre)² / (2 width²)).

    Parameters
    ----------
    height : float
        Height of the hill (rad²/s², per unit inertia).
    centre : float
        Its centre (rad).
    width : float
        Its standard deviation (rad, > 0).
    """

    height: float
    centre: float
    width: float

    def __post_init__(self) -> None:
        _check_fields(self, "magnets.", finite=("height", "centre"), positive=("width",))

    def potential(self, theta: Angles) -> Angles:
        u = (np.asarray(theta) - self.centre) / self.width
        return self.height * np.exp(-0.5 * u * u)

    def torque(self, theta: Angles) -> Angles:
        u = (np.asarray(theta) - self.centre) / self.width
        return self.height * u / self.width * np.exp(-0.5 * u * u)

    def torque_scalar(self, theta: float) -> float:
        u = (theta - self.centre) / self.width
        return self.height * u / self.width * math.exp(-0.5 * u * u)


#: The point-like magnet terms by their ``magnets.model`` name (the finite magnets, which
#: need magpylib, are added in :mod:`tbexp.model.pendulum`).
MAGNET_TERMS = {"dipole": DipoleMagnets, "inverse_cube": InverseCubeMagnets, "gaussian": GaussianHill}
