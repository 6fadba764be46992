"""The potential landscape of the pendulum: equilibrium, hill, critical energies, frequencies.

Pure functions of a :class:`~tbexp.model.pendulum.PendulumModel` (no I/O). They describe
the conservative part V(θ) (gravity plus magnets, per unit inertia) and the one-sided
barrier of Cases 2 and 3:

- the stable **equilibrium** θ_eq (shifted away from the block by the magnets, docs/physics.md §5);
- the **hill top**: the unstable equilibrium between the barrier and θ_eq (the paper's
  "unstable equilibrium point close to and in front of the steel block", appendix A2);
- the **critical energy** above θ_eq: the conservative energy needed to reach the barrier
  (the hill energy when there is a hill), and the **impact onset**: the input energy
  above which a release from rest *with damping and friction* reaches the barrier on its
  first swing (by simulation bisection) — the paper's "critical" energy of ~1e-2
  (Discussion);
- the **small-amplitude frequency** √V''(θ_eq) and the **frequency against energy** of the
  conservative motion (the period by quadrature between the turning points; with an
  elastic reflection at the barrier above the critical energy): softening is a frequency
  that falls as the energy grows (paper Results, Case 3);
- the **barrier contact torque** and the angles where friction can hold the pendulum.

Sign convention (docs/physics.md §5): the barrier on the negative side, the release on the positive one.

References
----------
Mojahed, Tsakmakidis, Bergman & Vakakis, *Exceeding the classical time-bandwidth product in
nonlinear time-invariant systems*: eq. (5) (the model), eq. (6) (impacts), appendix A2
(magnets), Discussion (critical energy ~1e-2 J kg⁻¹ m⁻²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate, optimize

from .pendulum import PendulumModel

__all__ = [
    "Landscape",
    "ImpactOnset",
    "landscape",
    "equilibrium",
    "hill_top",
    "critical_energy",
    "barrier_energy",
    "impact_onset",
    "small_amplitude_frequency",
    "curvature",
    "turning_points",
    "conservative_period",
    "frequency_at_energy",
    "frequency_energy_curve",
    "barrier_contact_torque",
    "barrier_holds",
    "rest_intervals",
    "release_angle_for_energy",
]


def equilibrium(model: PendulumModel) -> float:
    """The stable equilibrium θ_eq (rad) nearest the vertical (0 without magnets)."""
    return float(model.equilibrium())


def curvature(model: PendulumModel, theta: float, h: float = 1e-6) -> float:
    """V''(θ) (1/s²) by a central difference of the static torque (−V')."""
    return float(-(model.static_torque(theta + h) - model.static_torque(theta - h)) / (2.0 * h))


def small_amplitude_frequency(model: PendulumModel) -> float:
    """ω_s = √V''(θ_eq) (rad/s): the linearised frequency about the (shifted) equilibrium.

    Equals ω0 for the linear model without magnets (paper eq. 5).
    """
    k = curvature(model, equilibrium(model))
    if not k > 0:
        raise ValueError(f"the equilibrium is not stable (V'' = {k:.4g})")
    return math.sqrt(k)


def hill_top(model: PendulumModel) -> float | None:
    """The unstable equilibrium between the barrier and θ_eq nearest θ_eq (rad), or None.

    Without a barrier the search covers the side where the magnets sit (negative θ).
    """
    eq = equilibrium(model)
    _, unstable = model.equilibria()
    cand = unstable[unstable < eq]
    if model.barrier is not None:
        cand = cand[cand >= model.barrier.angle]
    return float(cand.max()) if cand.size else None


def barrier_energy(model: PendulumModel) -> float | None:
    """V(θc) − V(θ_eq): the potential at the barrier above the equilibrium (None: no barrier)."""
    if model.barrier is None:
        return None
    return float(model.potential(model.barrier.angle) - model.potential(equilibrium(model)))


def critical_energy(model: PendulumModel) -> float | None:
    """The conservative energy above θ_eq needed to reach the barrier (J kg⁻¹ m⁻²).

    The largest potential between θ_eq and the barrier: the hill energy V(θ_hill) − V(θ_eq)
    when a hill stands in front of the barrier, else the barrier energy. None without a
    barrier (no impacts ever). A release from rest with friction and damping needs a little
    more; see :func:`impact_onset`.
    """
    e_bar = barrier_energy(model)
    if e_bar is None:
        return None
    eq = equilibrium(model)
    top = hill_top(model)
    if top is None:
        return e_bar
    return max(e_bar, float(model.potential(top) - model.potential(eq)))


def barrier_contact_torque(model: PendulumModel) -> float | None:
    """The static torque −V'(θc) at the barrier (rad/s²), signed; None without a barrier.

    Its sign relative to the barrier side says whether the forces press the pendulum onto
    the block (``torque · side > 0``: a capture well between the hill and the block).
    """
    if model.barrier is None:
        return None
    return float(model.static_torque(model.barrier.angle))


def barrier_holds(model: PendulumModel) -> bool:
    """True when a pendulum brought to rest on the barrier stays there.

    Either the forces press it onto the block, or they pull it away by no more than the
    friction μ (the sticking rule on the total static torque, docs/physics.md §5).
    """
    tq = barrier_contact_torque(model)
    if tq is None or model.barrier is None:
        return False
    return bool(tq * model.barrier.side > 0 or abs(tq) <= model.mu)


def rest_intervals(model: PendulumModel, span: float = math.radians(10.0), n: int = 200001) -> list[tuple[float, float]]:
    """Angle intervals (rad) where friction can hold the pendulum at rest: |−V'(θ)| ≤ μ.

    One around the equilibrium (the dead band, ±μ/ω0² without magnets) and, with magnets,
    one around the hill top. Only the reachable side of the barrier is searched.
    """
    lo = -span if model.barrier is None else max(-span, model.barrier.angle)
    th = np.linspace(lo, span, n)
    ok = np.abs(np.asarray(model.static_torque(th), dtype=float)) <= model.mu
    out = []
    i = 0
    while i < n:
        if ok[i]:
            j = i
            while j + 1 < n and ok[j + 1]:
                j += 1
            out.append((float(th[i]), float(th[j])))
            i = j + 1
        else:
            i += 1
    return out


def release_angle_for_energy(model: PendulumModel, energy: float) -> float:
    """The release angle θ0 > θ_eq (rad) with input energy V(θ0) − V(θ_eq) = ``energy``."""
    if not energy > 0:
        raise ValueError(f"energy must be positive, got {energy!r}")
    eq = equilibrium(model)
    v0 = float(model.potential(eq))
    f = lambda th: float(model.potential(th)) - v0 - energy  # noqa: E731
    hi = eq + 1e-3
    while f(hi) < 0:
        hi = eq + 2.0 * (hi - eq)
        if hi > math.pi / 2:
            raise ValueError(f"no release angle below 90° has energy {energy!r}")
    return float(optimize.brentq(f, eq, hi, xtol=1e-14, rtol=1e-14))


def turning_points(model: PendulumModel, energy: float) -> tuple[float, float, bool]:
    """The turning points (θ−, θ+) of the conservative motion with ``energy`` above θ_eq.

    Returns ``(theta_minus, theta_plus, hits_barrier)``; when the energy exceeds the
    critical energy the motion reaches the barrier: ``theta_minus`` is then the barrier
    angle and ``hits_barrier`` is True.
    """
    eq = equilibrium(model)
    v0 = float(model.potential(eq))
    f = lambda th: float(model.potential(th)) - v0 - energy  # noqa: E731
    plus = release_angle_for_energy(model, energy)
    ec = critical_energy(model)
    if ec is not None and energy >= ec and model.barrier is not None:
        return float(model.barrier.angle), plus, True
    lo = eq - 1e-3
    while f(lo) < 0:
        lo = eq - 2.0 * (eq - lo)
        if lo < -math.pi / 2:
            raise ValueError(f"no left turning point for energy {energy!r}")
    return float(optimize.brentq(f, lo, eq, xtol=1e-14, rtol=1e-14)), plus, False


def _half_time(model: PendulumModel, eq: float, end: float, energy: float, v0: float) -> float:
    """∫ dθ / θ' from θ_eq to a turning point (or the barrier), θ = θ_eq + (end − θ_eq) sin φ."""
    a = end - eq

    def g(phi: float) -> float:
        th = eq + a * math.sin(phi)
        ke = energy - (float(model.potential(th)) - v0)
        if ke <= 0:
            # at the turning point: the limit a cos φ / sqrt(2 KE) is finite; use the slope
            slope = abs(float(model.static_torque(end)))
            return math.sqrt(abs(a) / slope) if slope > 0 else 0.0
        return abs(a) * math.cos(phi) / math.sqrt(2.0 * ke)

    # the substituted integrand is smooth: Gauss-Legendre converges exponentially; near the
    # separatrix (energy just above the hill, the orbit grazes its top) fall back to adaptive quad
    vals = []
    for n in (48, 96):
        x, w = np.polynomial.legendre.leggauss(n)
        phi = 0.25 * math.pi * (x + 1.0)
        vals.append(0.25 * math.pi * float(sum(wi * g(pi) for wi, pi in zip(w, phi, strict=False))))
    if abs(vals[1] - vals[0]) <= 1e-6 * abs(vals[1]):  # round-off in E − ΔV limits this at tiny E
        return vals[1]
    val, _ = integrate.quad(g, 0.0, math.pi / 2, limit=400, epsabs=0.0, epsrel=1e-9)
    return float(val)


def conservative_period(model: PendulumModel, energy: float) -> float:
    """Period (s) of the undamped, frictionless motion with ``energy`` above θ_eq.

    T = 2 ∫ dθ / √(2 (E − V(θ) + V(θ_eq))) between the turning points (quadrature after
    θ = θ_eq + (θ± − θ_eq) sin φ, which removes the turning-point singularities). Above the
    critical energy the motion reflects elastically (r = 1) at the barrier: the vibro-impact
    orbit whose frequency rises with energy (hardening, paper Fig. 3d).
    """
    if not energy > 0:
        raise ValueError(f"energy must be positive, got {energy!r}")
    eq = equilibrium(model)
    v0 = float(model.potential(eq))
    minus, plus, _ = turning_points(model, energy)
    return 2.0 * (_half_time(model, eq, plus, energy, v0) + _half_time(model, eq, minus, energy, v0))


def frequency_at_energy(model: PendulumModel, energy: float) -> float:
    """Frequency (Hz) of the conservative motion with ``energy`` above θ_eq (1 / period)."""
    return 1.0 / conservative_period(model, energy)


def frequency_energy_curve(model: PendulumModel, energies: float | np.ndarray) -> np.ndarray:
    """:func:`frequency_at_energy` (Hz) on an array of energies (the backbone curve)."""
    return np.array([frequency_at_energy(model, float(e)) for e in np.atleast_1d(energies)])


@dataclass(frozen=True)
class ImpactOnset:
    """Where impacts begin for a release from rest with damping and friction.

    Attributes
    ----------
    theta0 : float
        Smallest release angle (rad) whose first swing reaches the barrier (within ``tol``).
    energy : float
        Its input energy above θ_eq (J kg⁻¹ m⁻²).
    tol : float
        Bracket width of the bisection (rad).
    """

    theta0: float
    energy: float
    tol: float

    @property
    def theta0_deg(self) -> float:
        return math.degrees(self.theta0)


def _reaches_barrier(model: PendulumModel, theta0: float, duration: float) -> bool:
    from .simulate import simulate

    # the fast (compiled DOP853) solver for every model, linear ones included, so that the
    # bisection sees one solver's event location whatever the model
    rec = simulate(model, math.degrees(theta0), duration=duration, rate=50.0, solver="fast")
    return any(e.kind == "impact" for e in rec.events)


def impact_onset(model: PendulumModel, *, tol_deg: float = 1e-4, duration: float | None = None) -> ImpactOnset:
    """The release angle and input energy above which impacts occur (simulation bisection).

    The first swing goes toward the barrier and carries the most energy, so the simulation
    needs to cover it only (``duration``: two small-amplitude periods by default). The
    bracket starts at the conservative critical energy (never enough: friction and damping
    lose energy on the way) and doubles upward.

    Raises
    ------
    ValueError
        Without a barrier.
    """
    ec = critical_energy(model)
    if ec is None:
        raise ValueError("impact_onset: the model has no barrier")
    if duration is None:
        duration = 2.0 * 2.0 * math.pi / small_amplitude_frequency(model)
    lo = release_angle_for_energy(model, ec)
    if _reaches_barrier(model, lo, duration):  # pragma: no cover - friction always costs energy
        return ImpactOnset(lo, ec, 0.0)
    step = math.radians(0.05)
    hi = lo + step
    while not _reaches_barrier(model, hi, duration):
        lo, step = hi, 2.0 * step
        hi = lo + step
        if hi > math.pi / 2:
            raise ValueError("impact_onset: no release below 90° reaches the barrier")
    tol = math.radians(tol_deg)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if _reaches_barrier(model, mid, duration):
            hi = mid
        else:
            lo = mid
    return ImpactOnset(theta0=hi, energy=float(model.input_energy(hi)), tol=hi - lo)


@dataclass(frozen=True)
class Landscape:
    """Summary of the potential landscape (angles in rad, energies above θ_eq in J kg⁻¹ m⁻²).

    Attributes
    ----------
    equilibrium, hill_top, barrier_angle : float
        θ_eq, the unstable equilibrium in front of the barrier (None if none), θc.
    hill_energy, barrier_energy, critical_energy : float or None
        V(hill) − V(θ_eq), V(θc) − V(θ_eq), and the larger of the two (energy to reach
        the barrier conservatively).
    small_amplitude_frequency : float
        √V''(θ_eq) (rad/s).
    barrier_torque : float or None
        Static torque at the barrier (rad/s²), signed.
    barrier_holds : bool
        A pendulum at rest on the block stays there (capture possible).
    hill_to_barrier:
        Angular distance (rad) between the hill top and the barrier.
    """

    equilibrium: float
    hill_top: float | None
    barrier_angle: float | None
    hill_energy: float | None
    barrier_energy: float | None
    critical_energy: float | None
    small_amplitude_frequency: float
    barrier_torque: float | None
    barrier_holds: bool
    friction: float

    @property
    def hill_to_barrier(self) -> float | None:
        if self.hill_top is None or self.barrier_angle is None:
            return None
        return abs(self.hill_top - self.barrier_angle)

    @property
    def small_amplitude_frequency_hz(self) -> float:
        return self.small_amplitude_frequency / (2.0 * math.pi)

    def describe(self) -> dict[str, float]:
        """Flat, loggable summary in degrees, Hz and J kg⁻¹ m⁻² (missing values dropped)."""
        d = {
            "equilibrium_deg": math.degrees(self.equilibrium),
            "hill_top_deg": None if self.hill_top is None else math.degrees(self.hill_top),
            "barrier_angle_deg": None if self.barrier_angle is None else math.degrees(self.barrier_angle),
            "hill_to_barrier_deg": None if self.hill_to_barrier is None else math.degrees(self.hill_to_barrier),
            "hill_energy": self.hill_energy,
            "barrier_energy": self.barrier_energy,
            "critical_energy": self.critical_energy,
            "small_amplitude_frequency_hz": self.small_amplitude_frequency_hz,
            "barrier_torque": self.barrier_torque,
            "barrier_holds": float(self.barrier_holds),
        }
        return {k: float(v) for k, v in d.items() if v is not None}


def landscape(model: PendulumModel) -> Landscape:
    """The :class:`Landscape` of a model (no simulation; see :func:`impact_onset` for that)."""
    eq = equilibrium(model)
    top = hill_top(model)
    v0 = float(model.potential(eq))
    return Landscape(
        equilibrium=eq,
        hill_top=top,
        barrier_angle=model.barrier_angle,
        hill_energy=None if top is None else float(model.potential(top)) - v0,
        barrier_energy=barrier_energy(model),
        critical_energy=critical_energy(model),
        small_amplitude_frequency=small_amplitude_frequency(model),
        barrier_torque=barrier_contact_torque(model),
        barrier_holds=barrier_holds(model),
        friction=model.mu,
    )
