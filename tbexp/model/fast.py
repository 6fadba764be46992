"""Fast event-driven solver for nonlinear force terms (Case 3): compiled DOP853.

The method, tolerances and event semantics are those of the reference path
(:func:`tbexp.model.general.solve_general`, scipy's DOP853 segment by segment): velocity
zeros, friction sticking on the total static torque, barrier hits with restitution,
impact accumulation (chatter) ending in contact, and capture on the barrier. The whole
record is integrated in one numba-compiled call (:mod:`tbexp.model._fast_kernel`).

Force terms. The stiffness term (ω0² θ or ω0² sin θ) is computed in closed form. Every
other conservative term — the shipped magnets or any new one that provides
``torque(theta)`` vectorised over arrays, e.g. a finite-magnet model — is tabulated once
per model and θ range as a C² cubic spline on a uniform grid. The grid is refined until the
spline's largest deviation from the term's own ``torque`` at the grid midpoints (where a
cubic spline's error peaks) is below ``table_tol`` (default 1e-12 rad/s²). A force error δ
shifts θ by at most about δ/ω0² statically and δ·T/(2ω0) at resonance over a record of
length T: 2e-11 rad for 120 s, far below the 1e-8 rad this path is held to against the
reference (tests/test_model_fast.py). The samples' θ'' and potential come from the same
table (the potential from the spline's exact antiderivative). Which θ range: the interval the motion can reach
with its initial energy (the potential's level set around θ0, clipped at the barrier),
with a margin; if the motion ever leaves it, the solve is repeated on a wider table.

Compilation: numba with ``cache=True`` (see :mod:`tbexp.signal._jit` for an unwritable cache
directory); the first call in a fresh environment compiles (about 15 s of CPU,
docs/performance.md), later processes load the cache (under a second).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from ..record import Event
from .forces import LinearStiffness
from .pendulum import PendulumModel
from .solution import Solution, SolverOptions, solver_keywords

__all__ = ["solve_fast", "torque_table"]

_KINDS = ("velocity_zero", "impact", "contact", "stick")
_MARGIN = math.radians(1.0)
#: Largest tabulation error accepted when a term's torque cannot be tabulated to the asked
#: tolerance because refining stops helping (its own rounding or table noise): 1e-10 rad/s²
#: moves θ by at most ~2e-9 rad over 120 s (δ·T/(2ω0)), still well below the 1e-8 rad bound.
_TOL_FLOOR = 1e-10


@lru_cache(maxsize=1)
def _coefficients() -> tuple[np.ndarray, ...]:
    from scipy.integrate._ivp import dop853_coefficients as dc

    return tuple(
        np.ascontiguousarray(x, dtype=float)
        for x in (dc.A, dc.B, dc.C, dc.E3, dc.E5, dc.D)
    )


def _other_torque(model: PendulumModel, theta: np.ndarray) -> np.ndarray:
    tq = np.zeros_like(theta)
    for m in model.magnets:
        tq = tq + np.asarray(m.torque(theta), dtype=float)
    return tq


@lru_cache(maxsize=64)
def torque_table(
    model: PendulumModel, lo: float, hi: float, tol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray, float, float, float, float]:
    """Tabulate the model's non-stiffness torque on [lo, hi] as a C² cubic spline.

    Parameters
    ----------
    model : PendulumModel
        The model; its ``magnets`` terms are tabulated (their summed ``torque(theta)``).
    lo, hi : float
        The θ range (rad).
    tol : float
        Largest allowed deviation (rad/s²) of the spline from the terms' ``torque`` at
        the grid midpoints. The grid is halved until it is met; if halving stops reducing
        the error (the term's own noise floor), up to 1e-10 rad/s² is accepted.

    Returns
    -------
    coefficients : numpy.ndarray
        Shape (n, 4): on [lo + i h, lo + (i+1) h] the torque is
        ``((c0 x + c1) x + c2) x + c3`` with x the offset from the interval's start.
    antiderivative : numpy.ndarray
        Shape (n, 5): the spline's quartic antiderivative P (P(lo) = 0), so that the terms'
        potential is ``v_lo − P(θ)``.
    lo, h : float
        Grid start and spacing (rad).
    error : float
        The largest midpoint deviation found (rad/s²).
    v_lo : float
        The terms' own potential at ``lo``.

    Examples
    --------
    >>> import math
    >>> from tbexp.model import case_model
    >>> m = case_model("case3")
    >>> c, p, lo, h, err, v_lo = torque_table(m, math.radians(-1.5), math.radians(10.0))
    >>> err <= 1e-12 and c.shape[1] == 4
    True
    """
    from scipy.interpolate import CubicSpline

    width = hi - lo
    n = max(64, int(math.ceil(width / 4e-5)))
    err = previous = math.inf
    for _ in range(8):
        grid = np.linspace(lo, hi, n + 1)
        spline = CubicSpline(grid, _other_torque(model, grid), bc_type="not-a-knot")
        mid = 0.5 * (grid[:-1] + grid[1:])
        err = float(np.max(np.abs(spline(mid) - _other_torque(model, mid))))
        if err <= tol:
            break
        if err > previous / 4 and err <= _TOL_FLOOR:
            break  # the term's own noise floor (a tabulated or numerical model): good enough
        previous = err
        n *= 2
    if err > tol and not err <= _TOL_FLOOR:
        raise ValueError(
            f"fast solver: the magnet torque cannot be tabulated to {tol:g} rad/s² on "
            f"[{math.degrees(lo):.3g}°, {math.degrees(hi):.3g}°] (error {err:.3g}): "
            "is it smooth? use solver='dop853'"
        )
    coefs = np.ascontiguousarray(spline.c.T)
    pcoefs = np.ascontiguousarray(spline.antiderivative().c.T)
    v_lo = sum(float(m.potential(float(grid[0]))) for m in model.magnets)
    return coefs, pcoefs, float(grid[0]), float(grid[1] - grid[0]), err, v_lo


def _reachable(model: PendulumModel, theta0: float, omega_init: float) -> tuple[float, float]:
    """The θ interval reachable with the initial energy (the level set around θ0)."""
    grid = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 3601)  # 0.05° steps
    e0 = float(model.potential(theta0)) + 0.5 * omega_init * omega_init
    allowed = np.asarray(model.potential(grid), dtype=float) <= e0 + 1e-12 * max(1.0, abs(e0))
    k = int(np.argmin(np.abs(grid - theta0)))
    below = np.nonzero(~allowed[:k])[0]
    above = np.nonzero(~allowed[k + 1 :])[0]
    lo_k = int(below[-1]) if below.size else 0
    hi_k = k + 1 + int(above[0]) if above.size else grid.size - 1
    lo, hi = float(grid[lo_k]), float(grid[hi_k])
    b = model.barrier
    if b is not None:
        if b.side < 0:
            lo = max(lo, b.angle)
        else:
            hi = min(hi, b.angle)
    return min(lo, theta0), max(hi, theta0)


@solver_keywords()
def solve_fast(model: PendulumModel, theta0: float, *, table_tol: float = 1e-12, **options: Any) -> Solution:
    """Solve the non-smooth model with arbitrary conservative force terms, compiled.

    Parameters
    ----------
    model : PendulumModel
        Any model (linear or sin stiffness, any conservative extra terms with a vectorised
        ``torque(theta)``).
    theta0 : float
        Release angle (rad), on the side away from the barrier.
    table_tol : float
        Tabulation tolerance of the extra torque terms (rad/s², see :func:`torque_table`).
    duration, rate, omega_init, max_events, rtol, atol : float, float, float, int, float, float
        The options of :func:`tbexp.model.general.solve_general`, with the same defaults
        (:class:`~tbexp.model.solution.SolverOptions`).

    Returns
    -------
    Solution
        Samples, events and energies (``solver="fast"``); ``info`` holds the number of
        steps and the table's spacing and error.

    Examples
    --------
    >>> import math
    >>> from tbexp.model import case_model, solve_fast
    >>> sol = solve_fast(case_model("case3"), math.radians(6.9), duration=10.0)
    >>> sol.solver, sol.theta.size, sol.events[0].kind
    ('fast', 2401, 'impact')
    >>> e = sol.energies.total
    >>> bool(abs(e[-1] - e[0]) <= 1e-7 * e[0])
    True
    """
    opts = SolverOptions.from_keywords("solve_fast", options)
    from . import _fast_kernel as kern

    ts, t_stop = opts.times()
    n = ts.size
    bar = model.barrier
    has_bar = bar is not None
    thc = bar.angle if bar is not None else 0.0
    side = float(bar.side) if bar is not None else 0.0
    stiff = 0 if isinstance(model.stiffness, LinearStiffness) else 1
    lo, hi = _reachable(model, float(theta0), float(opts.omega_init))
    A, B, C, E3, E5, D = _coefficients()
    info: dict[str, Any] = {}
    for attempt in range(4):
        a, b = lo - _MARGIN * 2**attempt, hi + _MARGIN * 2**attempt
        if model.magnets:
            # round outward so that nearby release angles share one table
            step = math.radians(0.5)
            a, b = step * math.floor(a / step), step * math.ceil(b / step)
            tab, ptab, t_lo, h_tab, err, v_lo = torque_table(model, a, b, table_tol)
            info.update(table_spacing=h_tab, table_error=err, table_range=(t_lo, t_lo + h_tab * tab.shape[0]))
        else:
            tab, ptab, t_lo, h_tab, v_lo = np.empty((0, 4)), np.empty((0, 5)), 0.0, 1.0, 0.0
        safe_lo, safe_hi = a + 0.5 * _MARGIN, b - 0.5 * _MARGIN
        theta, omega = np.empty(n), np.empty(n)
        visc_s, fric_s, imp_s, sgn_s = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        ev, status, steps, t_end = kern.solve(
            ts, t_stop, float(theta0), float(opts.omega_init), model.damping, model.mu,
            model.mu * (1.0 + 4.0 * np.finfo(float).eps), has_bar, thc, side,
            bar.restitution if bar is not None else 0.0, bar.chatter_velocity if bar is not None else 0.0,
            stiff, model.omega0**2, tab, t_lo, h_tab,
            safe_lo if model.magnets else -math.inf, safe_hi if model.magnets else math.inf,
            float(opts.rtol), float(opts.atol), int(opts.max_events), A, B, C, E3, E5, D,
            theta, omega, visc_s, fric_s, imp_s, sgn_s,
        )
        if status != 2:
            break
    if status == 1:
        raise RuntimeError(
            f"fast solver: more than max_events={opts.max_events} events before t = {t_end:.6g} s "
            f"(θ0 = {math.degrees(theta0):.4g}°): impact accumulation or a runaway; "
            "raise max_events or barrier.chatter_velocity"
        )
    if status != 0:
        raise RuntimeError(
            f"fast solver: integration failed at t = {t_end:.6g} s (θ0 = {math.degrees(theta0):.4g}°)"
            + (": the motion left the tabulated range" if status == 2 else ": step size underflow")
        )
    info["steps"] = int(steps)
    events = tuple(
        Event(_KINDS[int(k)], float(t), float(th), float(vb), float(va)) for k, t, th, vb, va in ev
    )
    alpha, potential = np.empty(n), np.empty(n)
    kern.sample_terms(theta, omega, sgn_s, model.damping, model.mu, stiff, model.omega0**2, tab, ptab,
                      t_lo, h_tab, v_lo, alpha, potential)
    return Solution.from_motion(ts, theta, omega, alpha, events, potential=potential,
                                dissipated=(visc_s, fric_s, imp_s), solver="fast", info=info)
