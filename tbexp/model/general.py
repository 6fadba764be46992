"""General event-driven solver for nonlinear force terms (Case 3 magnets, sin gravity).

The motion is integrated segment by segment (between events, sgn(θ') is constant and
the right-hand side is smooth) with scipy's DOP853 at tight tolerances and dense output.
Events are located by its root finder on the dense output, then refined by a few
secant steps on the same interpolant:

- velocity zero (a turning point): the pendulum sticks when the total static torque
  (gravity plus magnets) lies within the friction band ±μ, else moves on;
- barrier hit: θ'⁺ = −r θ'⁻ at exactly the barrier angle;
- impact accumulation (chatter): a rebound slower than ``chatter_velocity`` leaves the
  pendulum on the barrier with zero velocity; if the forces hold it there (capture
  between the magnets' hill and the barrier) it rests there, else it is released.

The state carries the viscous dissipation λ∫θ'² dt as a third component, so the energy
balance is an independent check of the integration.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..record import Event
from .exact import _impact
from .pendulum import PendulumModel
from .solution import Solution, SolverOptions, solver_keywords

__all__ = ["solve_general"]


@solver_keywords()
def solve_general(model: PendulumModel, theta0: float, **options: Any) -> Solution:  # noqa: C901 - one event loop
    """Solve the non-smooth model with arbitrary conservative force terms.

    The reference path: scipy's DOP853 between events, each event located by
    ``solve_ivp``'s root finding on the dense output.

    Parameters
    ----------
    model : PendulumModel
        Any model (linear or sin stiffness, any magnets).
    theta0 : float
        Release angle (rad, away from the barrier).
    duration, rate, omega_init, max_events, rtol, atol : float, float, float, int, float, float
        Any field of :class:`~tbexp.model.solution.SolverOptions`: ``duration``, ``rate``,
        ``omega_init``, ``max_events`` and DOP853's ``rtol``, ``atol`` (default 1e-11, 1e-13).

    Returns
    -------
    Solution
        As :func:`tbexp.model.exact.solve_exact`, with ``solver="dop853"``.

    Examples
    --------
    >>> import math
    >>> from tbexp.model import case_model
    >>> sol = solve_general(case_model("case3"), math.radians(6.9), duration=5.0)
    >>> sol.solver, sol.events[0].kind
    ('dop853', 'impact')
    """
    opts = SolverOptions.from_keywords("solve_general", options)
    from scipy.integrate import solve_ivp  # lazy: keep `import tbexp` light

    lam = model.damping
    mu = model.mu
    bar = model.barrier
    thc = None if bar is None else bar.angle
    side = 0 if bar is None else bar.side
    torque = model.torque_function()
    mu_stick = mu * (1.0 + 4.0 * np.finfo(float).eps)

    ts, t_stop = opts.times()
    n = ts.size
    theta = np.empty(n)
    omega = np.empty(n)
    visc_s = np.empty(n)
    fric_s = np.empty(n)
    imp_s = np.empty(n)
    sgn_s = np.zeros(n)  # direction during the sample's segment (0: at rest)
    filled = 0  # samples [0, filled) are done

    events: list[Event] = []
    t = 0.0
    th = float(theta0)
    v = float(opts.omega_init)
    fric = imp = visc = 0.0
    n_events = 0

    def fill_rest(t_from: float, th_rest: float, v_rest: float = 0.0) -> None:
        nonlocal filled
        k = filled
        theta[k:] = th_rest
        omega[k:] = v_rest
        visc_s[k:] = visc
        fric_s[k:] = fric
        imp_s[k:] = imp
        sgn_s[k:] = 0.0
        filled = n

    while t < t_stop:
        if v == 0.0:
            tq = torque(th)
            at_barrier = thc is not None and th == thc
            if abs(tq) <= mu_stick or (at_barrier and tq * side > 0):
                events.append(Event("stick", t, th))
                fill_rest(t, th)
                break
            s = 1.0 if tq > 0 else -1.0
        else:
            s = 1.0 if v > 0 else -1.0

        f_s = mu * s

        def rhs(_t: float, y: np.ndarray, f_s: float = f_s) -> list[float]:
            th_, v_ = y.tolist()[:2]
            return [v_, torque(th_) - lam * v_ - f_s, lam * v_ * v_]

        def ev_vzero(_t: float, y: np.ndarray) -> float:
            return y[1]

        ev_vzero.terminal = True  # type: ignore[attr-defined]
        ev_vzero.direction = -s  # type: ignore[attr-defined]  # moving negative: v rises through 0
        evs = [ev_vzero]
        toward = thc is not None and s == side
        if toward:

            def ev_bar(_t: float, y: np.ndarray) -> float:
                return y[0] - thc

            ev_bar.terminal = True  # type: ignore[attr-defined]
            ev_bar.direction = side  # type: ignore[attr-defined]
            evs.append(ev_bar)

        sol = solve_ivp(
            rhs,
            (t, t_stop),
            (th, v, 0.0),
            method="DOP853",
            rtol=opts.rtol,
            atol=opts.atol,
            dense_output=True,
            events=evs,
        )
        if sol.status < 0:
            raise RuntimeError(f"general solver: integration failed at t = {t:.6g} s: {sol.message}")
        t_end = float(sol.t[-1])
        kind = None
        if sol.status == 1:
            if sol.t_events[0].size:
                kind, t_end = "velocity_zero", float(sol.t_events[0][0])
            if toward and sol.t_events[1].size and (kind is None or sol.t_events[1][0] <= t_end):
                kind, t_end = "impact", float(sol.t_events[1][0])
        y_end = sol.sol(t_end)
        # polish the event time with secant steps on the dense interpolant
        if kind is not None:
            comp, target = (1, 0.0) if kind == "velocity_zero" else (0, thc)
            t_a, g_a = t_end, y_end[comp] - target
            t_b = t_end - 1e-7 if t_end - 1e-7 > t else t_end + 1e-9
            g_b = sol.sol(t_b)[comp] - target
            for _ in range(4):
                if g_a == g_b or g_a == 0.0:
                    break
                t_c = t_a - g_a * (t_a - t_b) / (g_a - g_b)
                if not (t < t_c <= sol.t[-1] + 1e-12):
                    break
                t_b, g_b = t_a, g_a
                t_a, g_a = t_c, sol.sol(t_c)[comp] - target
            t_end = float(min(t_a, sol.t[-1]))
            y_end = sol.sol(t_end)

        # samples inside this segment
        # (a sample exactly at an event belongs to the next segment: post-event state)
        k1 = int(np.searchsorted(ts, t_end, side="left")) if kind is not None else n
        if k1 > filled:
            yk = sol.sol(ts[filled:k1])
            theta[filled:k1] = yk[0]
            omega[filled:k1] = yk[1]
            visc_s[filled:k1] = visc + yk[2]
            fric_s[filled:k1] = fric + mu * np.abs(yk[0] - th)
            imp_s[filled:k1] = imp
            sgn_s[filled:k1] = s
            filled = k1
        if kind is None:
            break

        th_new = float(y_end[0])
        v_new = float(y_end[1])
        visc += float(y_end[2])
        t = t_end
        if kind == "velocity_zero":
            fric += mu * abs(th_new - th)
            th, v = th_new, 0.0
            events.append(Event("velocity_zero", t, th))
        else:
            assert bar is not None and thc is not None
            fric += mu * abs(thc - th)
            th = thc
            v, imp, _ = _impact(bar, t, th, v_new, imp, events)
        n_events += 1
        if n_events > opts.max_events:
            raise RuntimeError(
                f"general solver: more than max_events={opts.max_events} events before t = {t:.6g} s "
                f"(θ0 = {math.degrees(theta0):.4g}°): impact accumulation or a runaway; "
                "raise max_events or barrier.chatter_velocity"
            )
    if filled < n:  # ended exactly at an event at the end of the record
        fill_rest(t, th, v)

    tq_s = model.static_torque(theta)
    alpha = np.where(sgn_s != 0, -lam * omega + tq_s - mu * sgn_s, 0.0)
    return Solution.from_motion(ts, theta, omega, alpha, events, potential=np.asarray(model.potential(theta), dtype=float),
                                dissipated=(visc_s, fric_s, imp_s), solver="dop853")
