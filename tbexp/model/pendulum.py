"""The non-smooth pendulum model: force terms composed, plus a one-sided rigid barrier.

    θ'' + λ θ' + V'(θ) + μ sgn(θ') = 0,   θ(0) = θ0, θ'(0) = 0     (paper eq. 5)

with V the stiffness potential (½ ω0² θ² or ω0² (1 − cos θ)) plus the magnets', and
impacts θ'⁺ = −r θ'⁻ at the barrier angle (paper eq. 6).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from typing import Any

import numpy as np

from .apparatus import BARRIER_SIDE, CLEARANCE, FRICTION, LENGTH, OMEGA0, RESTITUTION, VISCOUS
from .finite_magnets import FiniteMagnets
from .forces import (
    MAGNET_TERMS,
    Angles,
    CoulombFriction,
    InverseCubeMagnets,
    LinearStiffness,
    PendulumStiffness,
    ViscousDamping,
    _check_fields,
    _finite,
    _non_negative,
    _positive,
)

__all__ = ["Barrier", "PendulumModel", "MAGNET_MODELS", "barrier_defaults"]

MAGNET_MODELS = {**MAGNET_TERMS, "magpylib": FiniteMagnets}


def _check_impact_law(restitution: float, side: int, chatter_velocity: float, side_name: str) -> None:
    """The checks of a barrier's impact law (eq. 6), named as the caller names the side."""
    r = _finite("restitution", restitution)
    if not 0.0 <= r <= 1.0:
        raise ValueError(f"restitution must lie in [0, 1], got {r!r}")
    if side not in (-1, 1):
        raise ValueError(f"{side_name} must be -1 or +1, got {side!r}")
    _non_negative("chatter_velocity", chatter_velocity)


@dataclass(frozen=True)
class Barrier:
    """A one-sided rigid barrier with Newton restitution (paper eq. 6).

    Parameters
    ----------
    clearance : float
        δ, horizontal gap (m) between the ball and the block with the pendulum at rest.
    length : float
        L, pivot to ball centre (m); the barrier angle is θc = side · asin(δ / L).
    restitution : float
        r in [0, 1]: θ'⁺ = −r θ'⁻.
    side : int
        −1 (the block on the negative side, the default) or +1.
    chatter_velocity : float
        Rebound speed (rad/s) below which impact accumulation is resolved: the pendulum
        stays in contact with the barrier (and rests there if the forces hold it).
    """

    clearance: float
    length: float
    restitution: float = RESTITUTION
    side: int = BARRIER_SIDE
    chatter_velocity: float = 1e-6

    def __post_init__(self) -> None:
        _check_fields(self, positive=("clearance", "length"))
        _check_impact_law(self.restitution, self.side, self.chatter_velocity, "barrier side")
        if self.clearance >= self.length:
            raise ValueError(
                f"clearance ({self.clearance} m) must be smaller than the length ({self.length} m)"
            )

    @property
    def angle(self) -> float:
        """Barrier angle θc (rad), signed."""
        return self.side * math.asin(self.clearance / self.length)


def barrier_defaults() -> dict[str, Any]:
    """The barrier block of a case config where it says nothing: off, at the apparatus's clearance.

    The one statement of these defaults (``conf/case/_base.yaml`` states none of them; the
    structured schema, :class:`tbexp.experiment.config.schema.BarrierConfig`, reads them here).

    Examples
    --------
    >>> from tbexp.model.pendulum import barrier_defaults
    >>> barrier_defaults()["restitution"], barrier_defaults()["enabled"]
    (0.6, False)
    """
    return {"enabled": False, "clearance": CLEARANCE, "restitution": Barrier.restitution, "side": Barrier.side,
            "chatter_velocity": Barrier.chatter_velocity}


@dataclass(frozen=True)
class PendulumModel:
    """The reduced-order model of the pendulum, with its parameters in SI units per unit inertia.

    Build it from names with :meth:`from_params` (``omega0``, ``viscous`` λ, ``friction`` μ,
    ``length`` L, ``stiffness`` ``"linear"``/``"sin"``, ``clearance`` δ, ``restitution`` r,
    ``magnets``), or from a case config with :meth:`from_config`.

    Parameters
    ----------
    stiffness : LinearStiffness or PendulumStiffness
        The restoring term (ω0² θ or ω0² sin θ).
    viscous : ViscousDamping
        λ θ' (λ < 2 ω0: underdamped).
    friction : CoulombFriction
        μ sgn(θ').
    length : float
        L, pivot-to-ball distance (m); the barrier's clearance is measured along it.
    barrier : Barrier or None
        The one-sided rigid barrier (eq. 6), or none.
    magnets : tuple
        Extra conservative terms with ``potential(theta)`` and ``torque(theta)``
        (:class:`~tbexp.model.forces.DipoleMagnets`, :class:`InverseCubeMagnets`, :class:`~tbexp.model.forces.GaussianHill`,
        :class:`~tbexp.model.finite_magnets.FiniteMagnets`).
    name : str
        A label (the case name).

    Examples
    --------
    >>> from tbexp.model import PendulumModel
    >>> m = PendulumModel.from_params(omega0=2.9, viscous=0.02, friction=0.0)
    >>> m.is_linear, m.barrier is None
    (True, True)
    """

    stiffness: LinearStiffness | PendulumStiffness
    viscous: ViscousDamping
    friction: CoulombFriction
    length: float = LENGTH
    barrier: Barrier | None = None
    magnets: tuple = field(default_factory=tuple)
    name: str = "custom"

    def __post_init__(self) -> None:
        _positive("length", self.length)
        om = self.stiffness.omega0
        if self.viscous.coefficient >= 2 * om:
            raise ValueError(
                f"viscous damping λ = {self.viscous.coefficient} 1/s is not below 2·omega0 = {2 * om}:"
                " the model is for an underdamped pendulum"
            )

    # --- parameters -------------------------------------------------------------
    @property
    def omega0(self) -> float:
        return self.stiffness.omega0

    @property
    def damping(self) -> float:
        """λ (1/s)."""
        return self.viscous.coefficient

    @property
    def mu(self) -> float:
        """μ (rad/s²)."""
        return self.friction.coefficient

    @property
    def is_linear(self) -> bool:
        """True when the smooth part is linear (exact solver applies)."""
        return isinstance(self.stiffness, LinearStiffness) and not self.magnets

    @property
    def barrier_angle(self) -> float | None:
        return None if self.barrier is None else self.barrier.angle

    @classmethod
    def from_params(
        cls,
        *,
        omega0: float = OMEGA0,
        viscous: float = VISCOUS,
        friction: float = FRICTION,
        length: float = LENGTH,
        stiffness: str = "linear",
        clearance: float | None = None,
        restitution: float = Barrier.restitution,
        barrier_side: int = Barrier.side,
        chatter_velocity: float = Barrier.chatter_velocity,
        magnets: Any = (),
        name: str = "custom",
    ) -> PendulumModel:
        """Build a model from parameter names (``clearance=None``: no barrier)."""
        stiff: LinearStiffness | PendulumStiffness
        if stiffness == "linear":
            stiff = LinearStiffness(omega0)
        elif stiffness in ("sin", "pendulum", "nonlinear"):
            stiff = PendulumStiffness(omega0)
        else:
            raise ValueError(f"stiffness must be 'linear' or 'sin', got {stiffness!r}")
        # the barrier's parameters are validated even when there is no barrier (clearance=None),
        # so a bad override never passes silently
        _check_impact_law(restitution, barrier_side, chatter_velocity, "barrier_side")
        barrier = None
        if clearance is not None:
            barrier = Barrier(
                clearance=clearance,
                length=length,
                restitution=restitution,
                side=barrier_side,
                chatter_velocity=chatter_velocity,
            )
        if magnets is None:
            magnets = ()
        elif not isinstance(magnets, (tuple, list)):
            magnets = (magnets,)
        return cls(
            stiffness=stiff,
            viscous=ViscousDamping(viscous),
            friction=CoulombFriction(friction),
            length=_positive("length", length),
            barrier=barrier,
            magnets=tuple(magnets),
            name=name,
        )

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> PendulumModel:
        """Build a model from a case config mapping (``conf/case/*.yaml``)."""
        cfg = dict(cfg)
        barrier = dict(cfg.get("barrier") or {})
        mag_cfg = cfg.get("magnets")
        magnets: tuple = ()
        if mag_cfg:
            magnets = (magnets_from_config(dict(mag_cfg), length=float(cfg.get("length", LENGTH))),)
            if magnets == (None,):
                magnets = ()
        enabled = barrier.get("enabled", bool(barrier))
        return cls.from_params(
            omega0=cfg.get("omega0", OMEGA0),
            viscous=cfg.get("viscous", VISCOUS),
            friction=cfg.get("friction", FRICTION),
            length=cfg.get("length", LENGTH),
            stiffness=cfg.get("stiffness", "linear"),
            clearance=barrier.get("clearance") if enabled else None,
            restitution=barrier.get("restitution", Barrier.restitution),
            barrier_side=barrier.get("side", Barrier.side),
            chatter_velocity=barrier.get("chatter_velocity", Barrier.chatter_velocity),
            magnets=magnets,
            name=str(cfg.get("name", "custom")),
        )

    def with_params(self, **changes: Any) -> PendulumModel:
        """A copy with parameters changed by name (``viscous=0.01``, ``restitution=0.5``…)."""
        params = self.params()
        mags = list(self.magnets)
        unknown = []
        for key, value in changes.items():
            if key in params:
                params[key] = value
            elif key.startswith("magnets.") or key.startswith("magnet_"):
                attr = key.split(".", 1)[1] if "." in key else key[len("magnet_"):]
                if not mags or not any(attr in {f.name for f in fields(m)} for m in mags):
                    unknown.append(key)
                    continue
                mags = [replace(m, **{attr: value}) if attr in {f.name for f in fields(m)} else m for m in mags]
            else:
                unknown.append(key)
        if unknown:
            allowed = sorted(params) + [f"magnets.{f.name}" for m in mags for f in fields(m)]
            raise ValueError(f"unknown model parameter(s) {unknown}; known: {allowed}")
        params["magnets"] = tuple(mags)
        return PendulumModel.from_params(**params)

    def params(self) -> dict[str, Any]:
        """The parameters by name (what :meth:`from_params` takes)."""
        b = self.barrier
        return {
            "omega0": self.omega0,
            "viscous": self.damping,
            "friction": self.mu,
            "length": self.length,
            "stiffness": "linear" if isinstance(self.stiffness, LinearStiffness) else "sin",
            "clearance": None if b is None else b.clearance,
            "restitution": Barrier.restitution if b is None else b.restitution,
            "barrier_side": Barrier.side if b is None else b.side,
            "chatter_velocity": Barrier.chatter_velocity if b is None else b.chatter_velocity,
            "name": self.name,
        }

    def describe(self) -> dict[str, Any]:
        """Flat, loggable description of every parameter (floats, ints, strings)."""
        d = {k: v for k, v in self.params().items() if v is not None}
        if self.barrier is not None:
            d["barrier_angle_deg"] = math.degrees(self.barrier.angle)
        for i, m in enumerate(self.magnets):
            d[f"magnets.{i}.model"] = type(m).__name__
            for f in fields(m):
                d[f"magnets.{i}.{f.name}"] = getattr(m, f.name)
        return d

    # --- conservative part --------------------------------------------------------
    def potential(self, theta: Angles) -> Angles:
        """Total conservative potential V(θ) per unit inertia (stiffness + magnets)."""
        v = self.stiffness.potential(theta)
        for m in self.magnets:
            v = v + m.potential(theta)
        return v

    def static_torque(self, theta: Angles) -> Angles:
        """Total conservative torque −V'(θ) per unit inertia (rad/s²)."""
        tq = self.stiffness.torque(theta)
        for m in self.magnets:
            tq = tq + m.torque(theta)
        return tq

    def torque_function(self) -> Callable[[float], float]:
        """A fast scalar closure θ ↦ static torque (same values as :meth:`static_torque`)."""
        w02 = self.omega0**2
        mags = tuple(getattr(m, "torque_function", lambda m=m: m.torque_scalar)() for m in self.magnets)
        linear = isinstance(self.stiffness, LinearStiffness)
        sin = math.sin
        if not mags:
            if linear:
                return lambda theta: -w02 * theta
            return lambda theta: -w02 * sin(theta)
        if len(mags) == 1:
            m0 = mags[0]
            if linear:
                return lambda theta: m0(theta) - w02 * theta
            return lambda theta: m0(theta) - w02 * sin(theta)

        def torque(theta: float) -> float:
            tq = -w02 * theta if linear else -w02 * sin(theta)
            for m in mags:
                tq += m(theta)
            return tq

        return torque

    def equilibria(self, span: float = math.radians(30.0), n: int = 60001) -> tuple[np.ndarray, np.ndarray]:
        """Stable and unstable equilibria (rad) of the conservative part within ±span.

        Only the reachable side of the barrier is searched (from the barrier angle toward the
        release side): an equilibrium behind a rigid barrier can never be reached. The
        search is a sign scan of the static torque on ``n`` grid points, each crossing
        refined by Brent's method; results are cached per model.

        Returns
        -------
        stable, unstable:
            Sorted arrays of the angles where the static torque crosses zero downward
            (stable: a potential well) and upward (unstable: a potential hill top).
        """
        stable, unstable = _equilibria(self, float(span), int(n))
        return stable.copy(), unstable.copy()

    def equilibrium(self, near: float = 0.0) -> float:
        """The stable equilibrium angle (rad) nearest ``near`` (exactly 0 without magnets)."""
        if not self.magnets:
            return 0.0
        stable, _ = self.equilibria()
        if stable.size == 0:
            raise RuntimeError("no stable equilibrium within ±30°")
        return float(stable[np.argmin(np.abs(stable - near))])

    def input_energy(self, theta0: float) -> float:
        """Input energy per unit inertia: V(θ0) − V(θ_eq), released from rest (J kg⁻¹ m⁻²).

        For the linear model without magnets this is ½ ω0² θ0²; for the sin model
        ω0² (1 − cos θ0); with magnets the magnetic potential is included and the energy is
        measured above the shifted equilibrium (docs/physics.md §1, §5).
        """
        return float(self.potential(theta0) - self.potential(self.equilibrium()))

    def check_release(self, theta0: float) -> None:
        """Raise ValueError unless θ0 is a valid release angle for this model."""
        _finite("theta0", theta0)
        if self.barrier is not None and (theta0 == 0 or np.sign(theta0) == self.barrier.side):
            raise ValueError(
                f"theta0 = {math.degrees(theta0):.4g}° puts the barrier on the release side: "
                f"the barrier is on the {'negative' if self.barrier.side < 0 else 'positive'} side, "
                "release on the other side"
            )
        if abs(theta0) >= math.pi / 2:
            raise ValueError(f"theta0 = {math.degrees(theta0):.4g}° must be within ±90°")


@lru_cache(maxsize=256)
def _equilibria(model: PendulumModel, span: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    from scipy import optimize  # lazy: keep `import tbexp` light

    lo, hi = -span, span
    if model.barrier is not None:
        if model.barrier.side < 0:
            lo = max(lo, model.barrier.angle)
        else:
            hi = min(hi, model.barrier.angle)
    th = np.linspace(lo, hi, n)
    tq = np.asarray(model.static_torque(th), dtype=float)
    f = lambda x: float(model.static_torque(x))  # noqa: E731
    sg = np.sign(tq)
    stable: list[float] = []
    unstable: list[float] = []
    # strict crossings between grid points
    for i in np.nonzero(sg[:-1] * sg[1:] < 0)[0]:
        root = optimize.brentq(f, th[i], th[i + 1], xtol=1e-15, rtol=1e-15)
        (stable if tq[i] > 0 else unstable).append(root)
    # grid points where the torque is exactly zero (counted once, by its neighbours)
    for i in np.nonzero(sg == 0)[0]:
        left = sg[i - 1] if i > 0 else 0.0
        right = sg[i + 1] if i + 1 < n else 0.0
        if left > 0 and right < 0 or (left == 0 and right < 0) or (left > 0 and right == 0):
            stable.append(float(th[i]))
        elif left < 0 and right > 0 or (left == 0 and right > 0) or (left < 0 and right == 0):
            unstable.append(float(th[i]))
    return np.array(sorted(stable)), np.array(sorted(unstable))


def magnets_from_config(cfg: Mapping[str, Any], *, length: float) -> Any:
    """Build a magnet term from its config (``model: dipole | inverse_cube | gaussian | magpylib | none``)."""
    cfg = dict(cfg)
    model = cfg.pop("model", "dipole")
    cfg = {k: v for k, v in cfg.items() if v is not None}  # the schema's fields of other models are null
    cfg.pop("enabled", None)
    if model in (None, "none", False):
        return None
    try:
        cls = MAGNET_MODELS[model]
    except KeyError:
        raise ValueError(f"magnets.model must be one of {sorted(MAGNET_MODELS)} or 'none', got {model!r}") from None
    allowed = {f.name for f in fields(cls)}
    if cls is InverseCubeMagnets:
        cfg.setdefault("length", length)
    unknown = sorted(set(cfg) - allowed)
    if unknown:
        raise ValueError(f"magnets ({model}): unknown parameter(s) {unknown}; known: {sorted(allowed)}")
    return cls(**cfg)
