"""Shared test fixtures."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp


def reference_solve(
    torque,
    lam,
    mu,
    theta0,
    *,
    barrier=None,
    r=0.6,
    side=-1,
    duration=120.0,
    rate=240.0,
    omega_init=0.0,
    rtol=1e-12,
    atol=1e-14,
):
    """An independent reference for eq. (5) with a one-sided barrier (no tbexp code used).

    scipy DOP853, segment by segment with sgn(θ') fixed, restarted at every velocity zero and
    barrier hit located by solve_ivp's own event finder. ``torque(θ)`` is the conservative
    torque −V'(θ) (scalar). Returns ``(t, theta, omega, events)`` with events as
    ``(kind, time, theta, omega_before, omega_after)``. Rest: a velocity zero where
    |torque| ≤ μ, or on the barrier with the torque pushing into it.
    """
    ts = np.arange(int(math.floor(duration * rate + 1e-9)) + 1) / rate
    theta = np.full(ts.size, np.nan)
    omega = np.full(ts.size, np.nan)
    t, th, v = 0.0, float(theta0), float(omega_init)
    events = []
    k = 0
    while t < ts[-1]:
        if v == 0.0:
            tq = torque(th)
            if abs(tq) <= mu or (barrier is not None and th == barrier and tq * side > 0):
                theta[k:], omega[k:] = th, 0.0
                events.append(("stick", t, th, 0.0, 0.0))
                k = ts.size
                break
            s = math.copysign(1.0, tq)
        else:
            s = math.copysign(1.0, v)

        def rhs(_t, y, s=s):
            return [y[1], -lam * y[1] + torque(y[0]) - mu * s]

        def vzero(_t, y):
            return y[1]

        vzero.terminal, vzero.direction = True, -s
        evs = [vzero]
        if barrier is not None and s == side:

            def hit(_t, y):
                return y[0] - barrier

            hit.terminal, hit.direction = True, side
            evs.append(hit)
        sol = solve_ivp(rhs, (t, ts[-1]), [th, v], method="DOP853", rtol=rtol, atol=atol,
                        dense_output=True, events=evs)
        assert sol.status >= 0, sol.message
        cands = [(te[0], i) for i, te in enumerate(sol.t_events) if te.size]
        t_end, which = min(cands) if cands else (sol.t[-1], None)
        k1 = int(np.searchsorted(ts, t_end, side="left")) if which is not None else ts.size
        if k1 > k:
            y = sol.sol(ts[k:k1])
            theta[k:k1], omega[k:k1] = y[0], y[1]
            k = k1
        if which is None:
            break
        y_end = sol.sol(t_end)
        t = float(t_end)
        if which == 0:
            th, v = float(y_end[0]), 0.0
            events.append(("velocity_zero", t, th, 0.0, 0.0))
        else:
            th, vm = barrier, float(y_end[1])
            v = -r * vm
            events.append(("impact", t, th, vm, v))
    if k < ts.size:
        theta[k:], omega[k:] = th, v
    return ts, theta, omega, events


@pytest.fixture
def reference():
    """The independent scipy reference integrator :func:`reference_solve`."""
    return reference_solve
