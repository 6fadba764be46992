"""The record: one measured or simulated free response of the pendulum.

A :class:`Record` is what every source returns (simulator, video tracking, csv
file) and what every analyzer takes. Arrays are in SI units: s, rad, rad/s,
rad/s²; energies are per unit inertia (J kg⁻¹ m⁻², the paper's axes).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Event", "Energies", "Record"]

#: The fields the framework reads; a record built with them only in ``meta`` gets them from there.
_TYPED = ("theta0", "input_energy", "source", "model")


@dataclass(frozen=True)
class Event:
    """An exact event of the non-smooth motion.

    Attributes
    ----------
    kind : str
        ``"impact"`` (barrier hit: ``omega_before`` → ``omega_after = -r omega_before``),
        ``"velocity_zero"`` (turning point, the pendulum moves on),
        ``"stick"`` (a velocity zero inside the friction band: the pendulum rests for good),
        ``"contact"`` (impact accumulation ended: the pendulum stays on the barrier and
        is released or rests there).
    time, theta : float
        When and where (s, rad).
    omega_before, omega_after : float
        Angular velocity just before and just after the event (rad/s).
    """

    kind: str
    time: float
    theta: float
    omega_before: float = 0.0
    omega_after: float = 0.0


@dataclass(frozen=True)
class Energies:
    """Energy bookkeeping per unit inertia at every sample (J kg⁻¹ m⁻²).

    ``initial = kinetic + potential + viscous + friction + impact`` holds at every
    sample for the simulator's records (the energy balance).

    Attributes
    ----------
    kinetic : numpy.ndarray
        ½ θ'² (J kg⁻¹ m⁻²).
    potential : numpy.ndarray
        V(θ) above the rest position, stiffness and magnets (J kg⁻¹ m⁻²).
    viscous, friction, impact : numpy.ndarray
        Energy dissipated so far by viscous damping, Coulomb friction and the barrier's
        impacts (J kg⁻¹ m⁻², non-decreasing).

    Examples
    --------
    >>> import tbexp
    >>> e = tbexp.simulate("case2", 11.2, duration=20.0).energies
    >>> bool(abs(e.total[-1] - e.total[0]) < 1e-6 * e.total[0])
    True
    """

    kinetic: np.ndarray
    potential: np.ndarray
    viscous: np.ndarray
    friction: np.ndarray
    impact: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """Mechanical energy plus everything dissipated so far (constant in time)."""
        return self.kinetic + self.potential + self.viscous + self.friction + self.impact


@dataclass(frozen=True, eq=False)
class Record:
    """One free-response test: time series, exact events, energies and metadata.

    The four typed fields (``theta0``, ``input_energy``, ``source``, ``model``) default to
    ``None`` and are filled from ``meta`` (same key) when not given, so a source that
    still writes ``meta["theta0"]`` keeps working.

    Attributes
    ----------
    t, theta, omega, alpha : numpy.ndarray
        Time (s), angle (rad), angular velocity (rad/s), angular acceleration (rad/s²)
        on a uniform grid.
    events : tuple of Event
        Exact events (simulation) or detected ones (measurement), in time order.
    energies : Energies or None
        Energy bookkeeping (simulation only), else ``None``.
    meta : Mapping[str, Any]
        Free-form provenance (model parameters, rate, case, file, seed…).
    theta0 : float or None
        Release angle (rad) when known (simulation; measured: the first sample).
    input_energy : float or None
        Input energy per unit inertia (J kg⁻¹ m⁻²) when the source knows it exactly.
    source : str or None
        What made the record (``"simulated"``, ``"video"``, ``"csv"``, ``"simulated+noise"``…).
    model : PendulumModel or None
        The :class:`~tbexp.model.pendulum.PendulumModel` behind the record, when there is one
        (the ``input_energy`` analyzer evaluates its potential).

    Examples
    --------
    >>> import numpy as np
    >>> from tbexp.record import Record
    >>> t = np.arange(4) / 240.0
    >>> rec = Record(t, np.zeros(4), np.zeros(4), np.zeros(4), meta={"theta0": 0.1, "source": "csv"})
    >>> rec.theta0, rec.source, rec.input_energy
    (0.1, 'csv', None)
    """

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    events: tuple[Event, ...] = ()
    energies: Energies | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    theta0: float | None = None
    input_energy: float | None = None
    source: str | None = None
    model: object | None = None

    def __post_init__(self) -> None:
        for name in _TYPED:
            if getattr(self, name) is None and self.meta.get(name) is not None:
                object.__setattr__(self, name, self.meta[name])
        for name in ("theta0", "input_energy"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, float(value))
        if self.source is not None:
            object.__setattr__(self, "source", str(self.source))
        n = len(self.t)
        for name in ("theta", "omega", "alpha"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"Record.{name} has {len(getattr(self, name))} samples, t has {n}"
                )

    def __repr__(self) -> str:
        """A one-line summary: the arrays and the free-form ``meta`` are too long to print."""
        n = len(self.t)
        span = f"{float(self.t[-1] - self.t[0]):.6g} s" if n > 1 else "0 s"
        rate = f", {self.rate:.6g} Hz" if n > 1 else ""
        parts = [f"{n} samples{rate}, {span}"]
        if self.source is not None:
            parts.append(f"source={self.source!r}")
        if self.theta0 is not None:
            parts.append(f"theta0={self.theta0:.6g} rad")
        if self.input_energy is not None:
            parts.append(f"input_energy={self.input_energy:.6g}")
        if self.events:
            parts.append(f"{len(self.events)} events")
        if self.model is not None:
            parts.append(f"model={type(self.model).__name__}")
        if self.meta:
            parts.append(f"meta keys {sorted(map(str, self.meta))}")
        return f"Record({', '.join(parts)})"

    @property
    def rate(self) -> float:
        """Sampling rate (Hz)."""
        return float(self.meta.get("rate", 1.0 / (self.t[1] - self.t[0])))

    @property
    def dt(self) -> float:
        """Sampling interval (s)."""
        return float(self.t[1] - self.t[0])

    @property
    def impacts(self) -> tuple[Event, ...]:
        """The barrier impacts, in time order."""
        return tuple(e for e in self.events if e.kind == "impact")

    def replace(self, **changes: Any) -> Record:
        """A copy with some fields changed (``meta`` is merged, not replaced).

        A typed field named in the new ``meta`` (e.g. ``meta={"source": "simulated+noise"}``)
        follows it unless the field itself is given.
        """
        import dataclasses

        if "meta" in changes:
            new = dict(changes["meta"])
            changes["meta"] = {**self.meta, **new}
            for name in _TYPED:
                if name in new and name not in changes:
                    changes[name] = new[name]
        return dataclasses.replace(self, **changes)

    def until(self, t_end: float) -> Record:
        """The record cut at ``t_end`` (samples with t ≤ t_end; later events dropped)."""
        import dataclasses

        n = int(np.searchsorted(self.t, t_end, side="right"))
        n = max(n, 2)
        en = self.energies
        if en is not None:
            en = Energies(*(getattr(en, f.name)[:n] for f in dataclasses.fields(Energies)))
        return dataclasses.replace(
            self,
            t=self.t[:n],
            theta=self.theta[:n],
            omega=self.omega[:n],
            alpha=self.alpha[:n],
            events=tuple(e for e in self.events if e.time <= self.t[n - 1]),
            energies=en,
            meta={**self.meta, "duration": float(self.t[n - 1] - self.t[0])},
        )

