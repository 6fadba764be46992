"""Exact event-driven solver for the piecewise-linear pendulum (Cases 1 and 2).

Between events, sgn(θ') = s is constant and eq. (5) is the linear oscillator

    x'' + λ x' + ω0² x = 0,   x = θ − θ_s,   θ_s = −s μ / ω0²

whose solution is x(τ) = e^{−aτ} (A cos ω_d τ + B sin ω_d τ), a = λ/2, ω_d = √(ω0² − a²).
Velocity zeros follow in closed form (a phase of the velocity's sinusoid); barrier hits
are found by bracketed root finding on the closed form within a monotonic half swing
(machine precision, no time-stepping error). Energies are closed form too: the viscous
dissipation λ∫θ'² dt is integrated analytically, friction dissipation is μ × path length,
impact loss ½(θ'⁻² − θ'⁺²).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..record import Event
from .pendulum import Barrier, PendulumModel
from .solution import Solution, SolverOptions, sample_times, solver_keywords

__all__ = ["solve_exact", "sample_times"]

_EPS = np.finfo(float).eps


def _impact(bar: Barrier, t: float, th: float, v_minus: float, imp: float, events: list) -> tuple[float, float, bool]:
    """Apply one barrier impact (eq. 6) at ``(t, th)`` arriving with ``v_minus``.

    Appends the ``impact`` event, and the ``contact`` event when the rebound is below
    ``bar.chatter_velocity`` (impact accumulation resolved: the ball stays on the barrier
    with zero velocity), to ``events``. Returns ``(v, imp, contact)``: the velocity after
    the impact, the impact work per unit inertia ``imp`` plus what this impact dissipated,
    and whether the ball is now in contact. Shared by :func:`solve_exact` and
    :func:`tbexp.model.general.solve_general`.
    """
    v_plus = -bar.restitution * v_minus
    imp += 0.5 * (v_minus * v_minus - v_plus * v_plus)
    events.append(Event("impact", t, th, v_minus, v_plus))
    if abs(v_plus) < bar.chatter_velocity:
        imp += 0.5 * v_plus * v_plus
        events.append(Event("contact", t, th, v_plus, 0.0))
        return 0.0, imp, True
    return v_plus, imp, False


def _viscous_work_scalar(lam: float, C: float, D: float, a: float, wd: float, tau: float) -> float:
    """λ ∫_0^τ v(s)² ds for v = e^{−as}(C cos ω_d s + D sin ω_d s) (math only, for the event loop)."""
    if lam == 0.0:
        return 0.0
    b = 2.0 * a
    k = 2.0 * wd
    i0 = -math.expm1(-b * tau) / b
    e = math.exp(-b * tau)
    den = b * b + k * k
    sk, ck = math.sin(k * tau), math.cos(k * tau)
    ic = (e * (k * sk - b * ck) + b) / den
    is_ = (e * (-b * sk - k * ck) + k) / den
    return lam * (0.5 * (C * C + D * D) * i0 + 0.5 * (C * C - D * D) * ic + C * D * is_)


@solver_keywords(tolerances=False)
def solve_exact(model: PendulumModel, theta0: float, **options: Any) -> Solution:  # noqa: C901 - one event loop
    """Solve eq. (5) with a one-sided barrier (eq. 6) exactly.

    Parameters
    ----------
    model : PendulumModel
        A model whose smooth part is linear (``model.is_linear``).
    theta0 : float
        Release angle (rad), on the side away from the barrier.
    duration, rate, omega_init, max_events : float, float, float, int
        ``duration``, ``rate``, ``omega_init``, ``max_events``: the fields of
        :class:`~tbexp.model.solution.SolverOptions` but the tolerances (default: 120 s at
        240 Hz, from rest).

    Returns
    -------
    Solution
        Samples (see :func:`sample_times`), the exact event list (events up to the record's
        end only) and the energy bookkeeping (``solver="exact"``).

    Examples
    --------
    >>> import math
    >>> from tbexp.model import case_model
    >>> sol = solve_exact(case_model("case1"), math.radians(15.0), duration=5.0)
    >>> sol.solver, [e.kind for e in sol.events][:2]
    ('exact', ['velocity_zero', 'velocity_zero'])
    """
    opts = SolverOptions.from_keywords("solve_exact", options, tolerances=False)
    if not model.is_linear:
        raise ValueError("solve_exact needs a linear smooth part (linear stiffness, no magnets)")
    w0 = model.omega0
    w02 = w0 * w0
    lam = model.damping
    mu = model.mu
    a = 0.5 * lam
    wd = math.sqrt(w02 - a * a)
    band = mu / w02  # friction dead band half-width (rad)
    bar = model.barrier
    thc = None if bar is None else bar.angle
    side = 0 if bar is None else bar.side
    ts, t_stop = opts.times()
    mu_stick = mu * (1.0 + 4.0 * _EPS)  # |ω0² θ| ≤ μ, robust to the rounding of θ = ±μ/ω0²

    # segments: start time, centre θ_s, A, B, C, D, moving(0/1), start angle, dissipation at start
    seg_t, seg_c, seg_A, seg_B, seg_C, seg_D, seg_mv = [], [], [], [], [], [], []
    seg_th0, seg_fric, seg_imp, seg_visc = [], [], [], []
    events: list[Event] = []

    t = 0.0
    th = float(theta0)
    v = float(opts.omega_init)
    fric = imp = visc = 0.0

    def push_rest(t_: float, th_: float) -> None:
        seg_t.append(t_)
        seg_c.append(th_)
        seg_A.append(0.0)
        seg_B.append(0.0)
        seg_C.append(0.0)
        seg_D.append(0.0)
        seg_mv.append(0.0)
        seg_th0.append(th_)
        seg_fric.append(fric)
        seg_imp.append(imp)
        seg_visc.append(visc)

    n_events = 0
    while True:
        if v == 0.0:
            # at rest: stick if the restoring torque is within the friction band
            if abs(w02 * th) <= mu_stick:
                events.append(Event("stick", t, th))
                push_rest(t, th)
                break
            s = -1.0 if th > 0 else 1.0
        else:
            s = 1.0 if v > 0 else -1.0
        centre = -s * band
        A = th - centre
        B = (v + a * A) / wd
        C = v
        D = -(A * wd + a * B)
        # next velocity zero: C cos φ + D sin φ = 0, smallest φ in (0, π]
        if C == 0.0:
            phi = math.pi
        else:
            phi = (math.atan2(D, C) + 0.5 * math.pi) % math.pi
            if phi <= 0.0:
                phi = math.pi
        tau_end = phi / wd
        x_end = math.exp(-a * tau_end) * (A * math.cos(phi) + B * math.sin(phi))
        th_end = centre + x_end
        hit = thc is not None and s == side and (th_end - thc) * side > 0

        seg_t.append(t)
        seg_c.append(centre)
        seg_A.append(A)
        seg_B.append(B)
        seg_C.append(C)
        seg_D.append(D)
        seg_mv.append(1.0)
        seg_th0.append(th)
        seg_fric.append(fric)
        seg_imp.append(imp)
        seg_visc.append(visc)

        if hit:
            assert bar is not None and thc is not None
            target = thc - centre

            def g(tau: float, A: float = A, B: float = B, target: float = target) -> float:
                return math.exp(-a * tau) * (A * math.cos(wd * tau) + B * math.sin(wd * tau)) - target

            from scipy import optimize

            tau_hit = optimize.brentq(g, 0.0, tau_end, xtol=1e-16, rtol=4 * np.finfo(float).eps, maxiter=200)
            # Newton polish on the closed form (velocity is the derivative of x)
            for _ in range(2):
                vv = math.exp(-a * tau_hit) * (C * math.cos(wd * tau_hit) + D * math.sin(wd * tau_hit))
                if vv != 0.0:
                    nxt = tau_hit - g(tau_hit) / vv
                    if 0.0 < nxt < tau_end:
                        tau_hit = nxt
            v_minus = math.exp(-a * tau_hit) * (C * math.cos(wd * tau_hit) + D * math.sin(wd * tau_hit))
            visc += _viscous_work_scalar(lam, C, D, a, wd, tau_hit)
            fric += mu * abs(thc - th)
            t = t + tau_hit
            th = thc
            v, imp, contact = _impact(bar, t, th, v_minus, imp, events)
            if contact and -w02 * th * side > 0:  # forces push it into the barrier: rests there
                push_rest(t, th)
                break
        else:
            visc += _viscous_work_scalar(lam, C, D, a, wd, tau_end)
            fric += mu * abs(th_end - th)
            t = t + tau_end
            th = th_end
            v = 0.0
            events.append(Event("velocity_zero", t, th))
        n_events += 1
        if n_events > opts.max_events:
            raise RuntimeError(
                f"exact solver: more than max_events={opts.max_events} events before t = {t:.6g} s "
                f"(θ0 = {math.degrees(theta0):.4g}°); raise max_events or check the parameters"
            )
        if t >= t_stop:
            break

    # events after the record's end are not part of it
    events = [e for e in events if e.time <= t_stop]

    # --- sample on the uniform grid -----------------------------------------------------
    # Samples are grouped by segment (a searchsorted on the short list of segment starts,
    # then np.repeat of the per-segment constants); a final rest is filled with constants.
    # Each moving sample needs one expm1, one cos and one sin: the viscous work
    # λ∫v² = λ[P i0 + Q ic + R is] reuses them through double-angle formulas, with its
    # per-segment coefficients folded in below (i0 from expm1: exact also for tiny λ).
    # Only the final segment can be a rest (stick or capture), all others move.
    n = ts.size
    st = np.asarray(seg_t)
    kb = np.searchsorted(ts, st, side="left")  # first sample of each segment
    counts = np.diff(np.append(kb, n))
    k_move = n
    if seg_mv[-1] == 0.0:  # the record ends at rest
        k_move = int(kb[-1])
    nseg_move = len(st) - (1 if k_move < n else 0)
    cnt = counts[:nseg_move]

    def per_segment(values: list[float]) -> np.ndarray:
        return np.asarray(values[:nseg_move], dtype=float)

    theta = np.empty(n)
    omega = np.empty(n)
    alpha = np.empty(n)
    visc_s = np.empty(n)
    fric_s = np.empty(n)
    imp_s = np.empty(n)
    if k_move > 0:
        # Sample k of segment j sits at τ = mΔ + ε_j (m = k − k_j its local index, Δ = 1/rate,
        # ε_j ∈ [0, Δ) the segment start's offset from its first sample). The exponentials and
        # sinusoids factor: e^{−aτ} cos ω_dτ etc. are tables over m (a few hundred values)
        # rotated by per-segment constants in ε_j, so no per-sample transcendental is needed.
        k = k_move
        m_max = int(cnt.max())
        dt = 1.0 / opts.rate
        tm = np.arange(m_max) * dt
        em = np.exp(-a * tm)
        Ec, Es = em * np.cos(wd * tm), em * np.sin(wd * tm)
        s_t = per_segment(seg_t)
        s_k = kb[:nseg_move]
        eps_ = ts[np.minimum(s_k, n - 1)] - s_t  # a segment starting after the last sample has none
        ee = np.exp(-a * eps_)
        ce, se = np.cos(wd * eps_), np.sin(wd * eps_)
        sA, sB = per_segment(seg_A), per_segment(seg_B)
        sC, sD = per_segment(seg_C), per_segment(seg_D)
        m_idx = np.arange(k) - np.repeat(s_k, cnt)

        def rep(values: np.ndarray) -> np.ndarray:  # segment constants at their samples
            return np.repeat(values, cnt)

        ec_m = Ec[m_idx]
        es_m = Es[m_idx]
        x = ec_m * rep(ee * (sA * ce + sB * se))
        x += es_m * rep(ee * (sB * ce - sA * se))
        om_m = omega[:k]
        np.multiply(ec_m, rep(ee * (sC * ce + sD * se)), out=om_m)
        om_m += es_m * rep(ee * (sD * ce - sC * se))
        th_m = theta[:k]
        np.add(rep(per_segment(seg_c)), x, out=th_m)
        np.multiply(om_m, -lam, out=alpha[:k])
        x *= w02
        alpha[:k] -= x
        if lam > 0.0:
            # λ∫v² = P i0 + Q ic + R is folded into W − e^{−bτ}(W cos 2ω_dτ − U sin 2ω_dτ) + P i0,
            # with i0 = (1 − e^{−bτ}) / b from expm1 (no cancellation for small λ)
            b = 2.0 * a
            k2 = 2.0 * wd
            den = b * b + k2 * k2
            P = lam * 0.5 * (sC * sC + sD * sD)
            Q = lam * 0.5 * (sC * sC - sD * sD)
            R = lam * sC * sD
            U = (k2 * Q - b * R) / den
            W = (b * Q + k2 * R) / den
            e2m = em * em
            E2c, E2s = e2m * np.cos(k2 * tm), e2m * np.sin(k2 * tm)
            X1 = np.expm1(-b * tm)
            y1 = np.expm1(-b * eps_)
            ee2 = ee * ee
            c2e, s2e = np.cos(k2 * eps_), np.sin(k2 * eps_)
            Pb = P / b
            v_m = visc_s[:k]
            np.multiply(X1[m_idx], rep(-Pb * (1.0 + y1)), out=v_m)
            v_m += rep(per_segment(seg_visc) + W - Pb * y1)
            v_m -= E2c[m_idx] * rep(ee2 * (W * c2e - U * s2e))
            v_m += E2s[m_idx] * rep(ee2 * (W * s2e + U * c2e))
        else:
            visc_s[:k] = 0.0
        f_m = fric_s[:k]
        np.subtract(th_m, rep(per_segment(seg_th0)), out=f_m)
        np.abs(f_m, out=f_m)
        f_m *= mu
        f_m += rep(per_segment(seg_fric))
        imp_s[:k] = rep(per_segment(seg_imp))
    if k_move < n:
        theta[k_move:] = seg_c[-1]
        omega[k_move:] = 0.0
        alpha[k_move:] = 0.0
        visc_s[k_move:] = seg_visc[-1]
        fric_s[k_move:] = seg_fric[-1]
        imp_s[k_move:] = seg_imp[-1]
    potential = np.empty(n)
    if k_move > 0:
        np.multiply(theta[:k_move], theta[:k_move], out=potential[:k_move])
        potential[:k_move] *= 0.5 * w02
    if k_move < n:
        potential[k_move:] = 0.5 * w02 * seg_c[-1] * seg_c[-1]
    return Solution.from_motion(ts, theta, omega, alpha, events, potential=potential,
                                dissipated=(visc_s, fric_s, imp_s), solver="exact")
