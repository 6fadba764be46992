"""``tbexp.simulate``: one simulated free response as a :class:`~tbexp.record.Record`."""

from __future__ import annotations

import math
from typing import Any

from ..record import Record
from .cases import case_model
from .exact import solve_exact
from .general import solve_general
from .solution import SolverOptions

SOLVERS = ("auto", "exact", "fast", "dop853", "general")

__all__ = ["simulate"]


def simulate(
    case: Any,
    theta0_deg: float,
    *,
    duration: float = 120.0,
    rate: float = 240.0,
    solver: str = "auto",
    settle: float | None = None,
    **overrides: Any,
) -> Record:
    """Simulate a release from rest at ``theta0_deg`` degrees.

    Parameters
    ----------
    case : str, mapping or PendulumModel
        ``"case1"``, ``"case2"``, ``"case3"`` (the shipped configs), a case mapping, or a
        :class:`~tbexp.model.pendulum.PendulumModel`.
    theta0_deg : float
        Release angle in degrees, on the side away from the barrier (positive by default).
    duration, rate : float
        Record length (s) and sampling rate (Hz, default 240: the camera's).
    solver : str
        ``"exact"`` (closed form between events; linear smooth part only), ``"fast"``
        (compiled DOP853 with event location, any force terms: :func:`~tbexp.model.fast.solve_fast`),
        ``"dop853"`` (the reference: scipy's DOP853 with event location,
        :func:`~tbexp.model.general.solve_general`; ``"general"`` is the same) or ``"auto"``
        (exact whenever it applies, else fast; dop853 if numba is not installed).
    settle : float or None
        If given, ``duration`` is a maximum: the record ends ``settle`` seconds after the
        pendulum comes to rest for good (as the paper's videos, recorded until the pendulum
        settled), or at ``duration`` if it is still moving then.
    **overrides : Any
        Model parameters by name: ``omega0``, ``viscous`` (λ), ``friction`` (μ), ``length``,
        ``stiffness`` (``"linear"``/``"sin"``), ``clearance`` (δ; ``None`` removes the barrier),
        ``restitution`` (r), ``magnets.<field>`` (e.g. ``magnets.strength``), and the solver
        options ``max_events``, ``rtol``, ``atol``.

    Returns
    -------
    Record
        ``t``, ``theta``, ``omega``, ``alpha`` sampled at ``rate``, the exact events, the energy
        bookkeeping and ``meta`` with every parameter.

    Examples
    --------
    >>> import tbexp
    >>> rec = tbexp.simulate("case2", 11.2, duration=10.0)
    >>> rec.meta["solver"], rec.t.size, rec.impacts[0].kind
    ('exact', 2401, 'impact')
    >>> tbexp.simulate("case3", 6.9, duration=10.0).meta["solver"]
    'fast'
    """
    solver_opts = {k: overrides.pop(k) for k in ("max_events", "rtol", "atol") if k in overrides}
    model = case_model(case)
    if overrides:
        model = model.with_params(**overrides)
    SolverOptions(duration=duration, rate=rate, **solver_opts)  # checked before the release angle
    theta0 = math.radians(float(theta0_deg))
    model.check_release(theta0)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(map(repr, SOLVERS))}, got {solver!r}")
    if solver == "auto":
        solver = "exact" if model.is_linear else ("fast" if _have_numba() else "dop853")
    if solver == "exact":
        solver_opts.pop("rtol", None)
        solver_opts.pop("atol", None)
        out = solve_exact(model, theta0, duration=duration, rate=rate, **solver_opts)
    elif solver == "fast":
        from .fast import solve_fast

        out = solve_fast(model, theta0, duration=duration, rate=rate, **solver_opts)
    else:
        out = solve_general(model, theta0, duration=duration, rate=rate, **solver_opts)
    t, theta, omega, alpha, events, energies = out
    meta = {
        "source": "simulated",
        "solver": solver,
        "case": model.name,
        "theta0_deg": float(theta0_deg),
        "theta0": theta0,
        "rate": float(rate),
        "duration": float(duration),
        "input_energy": model.input_energy(theta0),
        "model": model,
        "params": model.describe(),
    }
    rec = Record(t=t, theta=theta, omega=omega, alpha=alpha, events=events, energies=energies, meta=meta)
    if settle is not None:
        if not (math.isfinite(settle) and settle >= 0):
            raise ValueError(f"settle must be a non-negative number of seconds, got {settle!r}")
        rest = [e.time for e in events if e.kind == "stick"]
        if rest and rest[0] + settle < t[-1]:
            rec = rec.until(rest[0] + settle)
    return rec


def _have_numba() -> bool:
    import importlib.util

    return importlib.util.find_spec("numba") is not None
