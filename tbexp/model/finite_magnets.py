"""Finite permanent magnets for Case 3, computed with magpylib and tabulated once.

The point-dipole term (:class:`tbexp.model.forces.DipoleMagnets`) is a far-field model of
magnets only a few centimetres from each other. :class:`FiniteMagnets` models the two fixed
stacks and the ball's magnet as finite, uniformly magnetised cylinders (or square cuboids),
with their dimensions and polarisation as parameters, and computes the magnetic force and
torque on the ball magnet with :func:`magpylib.getFT` (meshed target, exact source fields).

Geometry (the dipole model's, docs/physics.md §5): pivot at the origin, x horizontal toward the
release side, y up, z lateral. The ball magnet's centre is P = arm·(sin θ, −cos θ, 0), its
axis along −y at rest (it turns with the rod for ``ball_moment="radial"``, stays vertical for
``"vertical"``); the stacks' centres are S = (−offset, −arm − vertical, ±lateral) (z = 0 for
one stack), their axes vertical, polarised parallel to the ball magnet (side-by-side
repulsion).

The generalised torque about the pivot, per unit inertia,

    τ(θ) = [ (P × F)_z + T_z ] / I,

(T the torque on the ball magnet about its centre, counted only when it turns with the rod)
is evaluated once per configuration on a uniform θ grid over ``±span`` and interpolated by a
quintic spline (C⁴: the stiffness and its derivatives are continuous across the table); the potential is minus the spline's exact antiderivative, so the dynamics
conserve energy to the integrator's tolerance. Outside the table the term continues as the
equivalent point dipole (same moments), shifted to match the table's end values; there the
magnets are more than ~30 magnet sizes apart and the two agree to better than 1e-3.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from .forces import Angles, DipoleMagnets, _check_fields, _choice, _finite, _integer

__all__ = ["FiniteMagnets", "MU0", "magnet_volume"]

MU0 = 4e-7 * math.pi  # vacuum permeability (T m / A); magpylib's mu_0 agrees to 1e-9


def magnet_volume(shape: str, diameter: float, height: float) -> float:
    """Volume (m³) of a cylinder of ``diameter`` or a square cuboid of side ``diameter``."""
    if shape == "cylinder":
        return math.pi * 0.25 * diameter * diameter * height
    return diameter * diameter * height


@dataclass(frozen=True)
class FiniteMagnets:
    """Repulsive finite magnets: two (or one) fixed stacks at the block and one on the ball.

    Parameters
    ----------
    shape:
        ``"cylinder"`` (diameter × height, axis vertical) or ``"cuboid"`` (side × side × height).
    stack_diameter, stack_height:
        One fixed magnet's diameter (cuboid: side) and height (m); ½ in × ½ in by default.
    stack_count:
        Magnets per stack, stacked along the vertical axis (a stack is one magnet of height
        ``stack_count · stack_height``, centred at S).
    stack_polarization:
        J = μ0 M of the fixed magnets (T); N42 has a remanence of 1.29–1.32 T.
    ball_diameter, ball_height, ball_polarization:
        The ball magnet (m, m, T); a ¼-in disc by default.
    inertia:
        I, moment of inertia of the pendulum about the pivot (kg m²); the torque is divided
        by it (per-unit-inertia units, as every force term).
    offset, lateral, vertical, arm, stacks, ball_moment:
        Placement, as :class:`~tbexp.model.forces.DipoleMagnets`.
    span, table_points:
        The torque table: ``table_points`` uniform angles over [−span, span] (rad).
    meshing:
        Cells of the ball magnet in magpylib's force computation.
    """

    shape: str = "cylinder"
    stack_diameter: float = 0.0127
    stack_height: float = 0.0127
    stack_count: int = 2
    stack_polarization: float = 1.32
    ball_diameter: float = 0.00635
    ball_height: float = 0.00635
    ball_polarization: float = 1.32
    inertia: float = 0.770
    offset: float = 0.024
    lateral: float = 0.0381
    vertical: float = 0.0
    arm: float = 1.1966
    stacks: int = 2
    ball_moment: str = "radial"
    span: float = 0.6
    table_points: int = 2401
    meshing: int = 64

    def __post_init__(self) -> None:
        _choice("magnets.shape", self.shape, ("cylinder", "cuboid"))
        _check_fields(self, "magnets.",
                      positive=("stack_diameter", "stack_height", "ball_diameter", "ball_height", "inertia", "arm"),
                      finite=("stack_polarization", "ball_polarization", "offset", "vertical"),
                      non_negative=("lateral",))
        _integer("magnets.stack_count", self.stack_count)
        _choice("magnets.stacks", self.stacks, (1, 2))
        _choice("magnets.ball_moment", self.ball_moment, ("vertical", "radial"))
        if not 0 < _finite("magnets.span", self.span) < math.pi / 2:
            raise ValueError(f"magnets.span must lie in (0, pi/2) rad, got {self.span!r}")
        _integer("magnets.table_points", self.table_points, 16)
        _integer("magnets.meshing", self.meshing)
        # the ball magnet must clear the stacks everywhere on its arc
        reach = 0.5 * (self.stack_diameter + self.ball_diameter) * (math.sqrt(2) if self.shape == "cuboid" else 1.0)
        vreach = 0.5 * (self.stack_count * self.stack_height + self.ball_height)
        if self.stacks == 2 and self.lateral <= reach or self.stacks == 1 and abs(self.vertical) <= vreach:
            raise ValueError(
                f"magnets: the ball magnet would pass through a stack (lateral {self.lateral} m, "
                f"vertical {self.vertical} m, magnet sizes {self.stack_diameter}/{self.ball_diameter} m)"
            )

    # --- equivalent dipoles ---------------------------------------------------------------
    @property
    def stack_moment(self) -> float:
        """|m_s| = J V / μ0 of one stack (A m²)."""
        v = self.stack_count * magnet_volume(self.shape, self.stack_diameter, self.stack_height)
        return self.stack_polarization * v / MU0

    @property
    def ball_magnet_moment(self) -> float:
        """|m_b| = J V / μ0 of the ball magnet (A m²)."""
        return self.ball_polarization * magnet_volume(self.shape, self.ball_diameter, self.ball_height) / MU0

    @property
    def dipole_strength(self) -> float:
        """C = μ0 |m_b| |m_s| / (4π I) per stack (m³/s²): the equivalent point dipoles' constant."""
        return MU0 * self.ball_magnet_moment * self.stack_moment / (4 * math.pi * self.inertia)

    def equivalent_dipole(self) -> DipoleMagnets:
        """The point-dipole term with the same moments and placement (the far-field limit)."""
        return DipoleMagnets(strength=self.dipole_strength, offset=self.offset, lateral=self.lateral,
                             vertical=self.vertical, arm=self.arm, stacks=self.stacks,
                             ball_moment=self.ball_moment)

    # --- the magpylib computation -------------------------------------------------------
    def compute_torque(self, theta: Angles) -> np.ndarray:
        """τ(θ) (rad/s²) straight from magpylib, without the table (slow; vectorised)."""
        import magpylib as magpy
        from scipy.spatial.transform import Rotation

        th = np.atleast_1d(np.asarray(theta, dtype=float))
        up = Rotation.from_euler("x", 90, degrees=True)  # local z (the magnet's axis) -> -y

        def magnet(d: float, h: float, pol: float, **kw: Any) -> Any:  # a magpylib magnet
            if self.shape == "cylinder":
                return magpy.magnet.Cylinder(dimension=(d, h), polarization=(0, 0, pol), **kw)
            return magpy.magnet.Cuboid(dimension=(d, d, h), polarization=(0, 0, pol), **kw)

        zs = (self.lateral, -self.lateral) if self.stacks == 2 else (0.0,)
        sources = [
            magnet(self.stack_diameter, self.stack_count * self.stack_height, self.stack_polarization,
                   position=(-self.offset, -self.arm - self.vertical, z), orientation=up)
            for z in zs
        ]
        pos = self.arm * np.c_[np.sin(th), -np.cos(th), np.zeros_like(th)]
        if self.ball_moment == "radial":
            orient = Rotation.from_euler("z", th[:, None]) * up
        else:
            orient = Rotation.from_quat(np.tile(up.as_quat(), (th.size, 1)))
        ball = magnet(self.ball_diameter, self.ball_height, self.ball_polarization, position=pos, orientation=orient)
        eps = 1e-5 * min(self.ball_diameter, self.ball_height)
        F, T = magpy.getFT(sources, ball, meshing=int(self.meshing), eps=eps, squeeze=False)
        F = F.sum(axis=0).reshape(th.size, 3)  # (sources, path, targets, 3) -> (path, 3)
        T = T.sum(axis=0).reshape(th.size, 3)
        tz = pos[:, 0] * F[:, 1] - pos[:, 1] * F[:, 0]
        if self.ball_moment == "radial":
            tz = tz + T[:, 2]
        return tz / self.inertia

    def table(self) -> _Table:
        """The cached torque table of this configuration."""
        return _table(self)

    # --- the force-term interface ---------------------------------------------------------
    def potential(self, theta: Angles) -> Angles:
        return self.table().potential(theta)

    def torque(self, theta: Angles) -> Angles:
        return self.table().torque(theta)

    def stiffness(self, theta: Angles) -> Angles:
        """d(−torque)/dθ from the spline (continuous: the spline is C⁴)."""
        return self.table().stiffness(theta)

    def torque_scalar(self, theta: float) -> float:
        return self.table().scalar(theta)

    def torque_function(self) -> Callable[[float], float]:
        """A scalar θ ↦ torque closure (the ODE's hot path): Horner on the table's quintic."""
        return self.table().scalar


class _Table:
    """Quintic (C⁴) spline of τ(θ) on a uniform grid, its antiderivative, and the far-field tails."""

    def __init__(self, magnets: FiniteMagnets):
        from scipy.interpolate import PPoly, make_interp_spline

        lo, hi = -float(magnets.span), float(magnets.span)
        n = int(magnets.table_points)
        self.grid = np.linspace(lo, hi, n)
        self.values = magnets.compute_torque(self.grid)
        # quintic interpolating spline: C⁴ inside the table (a cubic's jumps in τ''' at the knots
        # cost DOP853 two orders of magnitude in the energy balance)
        # The end conditions are the equivalent dipole's τ' and τ'' there, so the tails join in C².
        self.dipole = magnets.equivalent_dipole()
        bc = ([(1, _deriv(self.dipole.torque, lo, 1)), (2, _deriv(self.dipole.torque, lo, 2))],
              [(1, _deriv(self.dipole.torque, hi, 1)), (2, _deriv(self.dipole.torque, hi, 2))])
        self.spline = PPoly.from_spline(make_interp_spline(self.grid, self.values, k=5, bc_type=bc))
        self.anti = self.spline.antiderivative()
        self.lo, self.hi = lo, hi
        # potential: −∫τ, anchored to the equivalent dipole's energy at the lower end
        self.v_lo = float(self.dipole.potential(lo))
        self.v_hi = self.v_lo - float(self.anti(hi) - self.anti(lo))
        self.a_lo = float(self.anti(lo))
        # the tails: the dipole shifted to the table's end values (torque continuous)
        self.t_shift_lo = float(self.values[0] - self.dipole.torque(lo))
        self.t_shift_hi = float(self.values[-1] - self.dipole.torque(hi))
        self.u_shift_lo = self.v_lo - float(self.dipole.potential(lo))
        self.u_shift_hi = self.v_hi - float(self.dipole.potential(hi))
        # scalar Horner coefficients (plain floats: the ODE evaluates millions of times)
        # (PPoly.from_spline keeps the B-spline's knots: the breakpoints are the grid points,
        # with the repeated end knots as zero-length pieces)
        c, x = self.spline.c, self.spline.x
        first = int(np.searchsorted(x, lo, side="right")) - 1
        self._c = [tuple(map(float, c[:, i])) for i in range(first, first + n - 1)]
        self._x = [float(v) for v in x[first:first + n - 1]]
        if not np.allclose(self._x, self.grid[:-1], rtol=0, atol=1e-12):
            raise RuntimeError("finite magnets: the torque table's breakpoints are not the grid")
        self._inv_h = (n - 1) / (hi - lo)
        self._n1 = n - 1
        self._dip = self.dipole.torque_function()

    def _split(self, theta: Angles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = np.asarray(theta, dtype=float)
        return th, th < self.lo, th > self.hi

    def torque(self, theta: Angles) -> Angles:
        th, below, above = self._split(theta)
        out = self.spline(np.clip(th, self.lo, self.hi))
        if below.any() or above.any():
            dip = self.dipole.torque(th)
            out = np.where(below, dip + self.t_shift_lo, np.where(above, dip + self.t_shift_hi, out))
        return out if out.ndim else float(out)

    def potential(self, theta: Angles) -> Angles:
        th, below, above = self._split(theta)
        out = self.v_lo - (self.anti(np.clip(th, self.lo, self.hi)) - self.a_lo)
        if below.any() or above.any():
            # −∫ of the shifted tail torque: the dipole's potential minus the shift's ramp
            dip = self.dipole.potential(th)
            lo = dip + self.u_shift_lo - self.t_shift_lo * (th - self.lo)
            hi = dip + self.u_shift_hi - self.t_shift_hi * (th - self.hi)
            out = np.where(below, lo, np.where(above, hi, out))
        return out if out.ndim else float(out)

    def stiffness(self, theta: Angles) -> Angles:
        th, below, above = self._split(theta)
        out = -self.spline(np.clip(th, self.lo, self.hi), 1)
        if below.any() or above.any():
            h = 1e-6
            dip = -(self.dipole.torque(th + h) - self.dipole.torque(th - h)) / (2 * h)
            out = np.where(below | above, dip, out)
        return out if out.ndim else float(out)

    def scalar(self, theta: float) -> float:
        i = int((theta - self.lo) * self._inv_h) if theta >= self.lo else -1
        if 0 <= i < self._n1 or theta == self.hi:
            i = min(i, self._n1 - 1)
            a, b, c, d, e, f = self._c[i]
            x = theta - self._x[i]
            return ((((a * x + b) * x + c) * x + d) * x + e) * x + f
        return self._dip(theta) + (self.t_shift_lo if theta < self.lo else self.t_shift_hi)


def _deriv(f: Callable[[float], Angles], x: float, order: int, h: float = 1e-4) -> float:
    """Central finite difference of order 1 or 2 (the dipole tail is smooth on this scale)."""
    if order == 1:
        return float((f(x + h) - f(x - h)) / (2 * h))
    return float((f(x + h) - 2 * f(x) + f(x - h)) / (h * h))


@lru_cache(maxsize=64)
def _table(magnets: FiniteMagnets) -> _Table:
    return _Table(magnets)
