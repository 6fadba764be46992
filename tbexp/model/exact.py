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

import numpy as np
from scipy import optimize

from ..record import Energies, Event
from .pendulum import PendulumModel

__all__ = ["solve_exact", "sample_times"]

_EPS = np.finfo(float).eps


def sample_times(duration: float, rate: float) -> np.ndarray:
    """The uniform sample grid t_k = k / rate, k = 0 … ⌊duration · rate⌋ (never past ``duration``).

    A tolerance of 1e-9 samples absorbs rounding in ``duration · rate`` (120 s at 240 Hz
    gives 28 801 samples).
    """
    n = int(math.floor(duration * rate + 1e-9)) + 1
    return np.arange(n) / rate


def _viscous_work_scalar(lam, C, D, a, wd, tau):
    """Scalar (math-only) version of :func:`_viscous_work`, for the event loop."""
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


def _viscous_work(lam, C, D, a, wd, tau):
    """λ ∫_0^τ v(s)² ds for v = e^{−as}(C cos ω_d s + D sin ω_d s) (vectorised)."""
    b = 2.0 * a
    k = 2.0 * wd
    if b > 0:
        i0 = -np.expm1(-b * tau) / b
    else:
        i0 = tau
    e = np.exp(-b * tau)
    den = b * b + k * k
    ic = (e * (k * np.sin(k * tau) - b * np.cos(k * tau)) + b) / den
    is_ = (e * (-b * np.sin(k * tau) - k * np.cos(k * tau)) + k) / den
    return lam * (0.5 * (C * C + D * D) * i0 + 0.5 * (C * C - D * D) * ic + C * D * is_)


def solve_exact(
    model: PendulumModel,
    theta0: float,
    *,
    duration: float = 120.0,
    rate: float = 240.0,
    omega_init: float = 0.0,
    max_events: int = 100_000,
):
    """Solve eq. (5) with a one-sided barrier (eq. 6) exactly.

    Parameters
    ----------
    model:
        A model whose smooth part is linear (``model.is_linear``).
    theta0:
        Release angle (rad), on the side away from the barrier.
    duration, rate:
        Record length (s) and sampling rate (Hz); samples at t = k / rate, k = 0 … duration·rate.
    omega_init:
        Initial angular velocity (rad/s); 0 for a release from rest.
    max_events:
        Guard against runaway event sequences: a clear RuntimeError beyond it.

    Returns
    -------
    t, theta, omega, alpha, events, energies
        Samples (see :func:`sample_times`), the exact event list (events up to the record's
        end only) and the energy bookkeeping.
    """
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
    ts = sample_times(duration, rate)
    t_stop = max(float(duration), float(ts[-1]))  # the record's end
    mu_stick = mu * (1.0 + 4.0 * _EPS)  # |ω0² θ| ≤ μ, robust to the rounding of θ = ±μ/ω0²

    # segments: start time, centre θ_s, A, B, C, D, moving(0/1), start angle, dissipation at start
    seg_t, seg_c, seg_A, seg_B, seg_C, seg_D, seg_mv = [], [], [], [], [], [], []
    seg_th0, seg_fric, seg_imp, seg_visc = [], [], [], []
    events: list[Event] = []

    t = 0.0
    th = float(theta0)
    v = float(omega_init)
    fric = imp = visc = 0.0

    def push_rest(t_, th_):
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
            target = thc - centre

            def g(tau):
                return math.exp(-a * tau) * (A * math.cos(wd * tau) + B * math.sin(wd * tau)) - target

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
            v_plus = -bar.restitution * v_minus
            imp += 0.5 * (v_minus * v_minus - v_plus * v_plus)
            events.append(Event("impact", t, th, v_minus, v_plus))
            if abs(v_plus) < bar.chatter_velocity:
                # impact accumulation resolved: the ball stays on the barrier with zero velocity
                imp += 0.5 * v_plus * v_plus
                events.append(Event("contact", t, th, v_plus, 0.0))
                v = 0.0
                if -w02 * th * side > 0:  # forces push it into the barrier: rests there
                    push_rest(t, th)
                    break
            else:
                v = v_plus
        else:
            visc += _viscous_work_scalar(lam, C, D, a, wd, tau_end)
            fric += mu * abs(th_end - th)
            t = t + tau_end
            th = th_end
            v = 0.0
            events.append(Event("velocity_zero", t, th))
        n_events += 1
        if n_events > max_events:
            raise RuntimeError(
                f"exact solver: more than max_events={max_events} events before t = {t:.6g} s "
                f"(θ0 = {math.degrees(theta0):.4g}°); raise max_events or check the parameters"
            )
        if t >= t_stop:
            break

    # events after the record's end are not part of it
    events = [e for e in events if e.time <= t_stop]

    # --- sample on the uniform grid -----------------------------------------------------
    st = np.asarray(seg_t)
    idx = np.searchsorted(st, ts, side="right") - 1
    idx = np.clip(idx, 0, len(st) - 1)
    tau = ts - st[idx]
    cA = np.asarray(seg_A)[idx]
    cB = np.asarray(seg_B)[idx]
    cC = np.asarray(seg_C)[idx]
    cD = np.asarray(seg_D)[idx]
    mv = np.asarray(seg_mv)[idx]
    cen = np.asarray(seg_c)[idx]
    e = np.exp(-a * tau)
    cw = np.cos(wd * tau)
    sw = np.sin(wd * tau)
    x = e * (cA * cw + cB * sw)
    theta = cen + x
    omega = e * (cC * cw + cD * sw)
    alpha = mv * (-lam * omega - w02 * x)
    vwork = np.where(mv > 0, _viscous_work(lam, cC, cD, a, wd, tau), 0.0)
    energies = Energies(
        kinetic=0.5 * omega * omega,
        potential=0.5 * w02 * theta * theta,
        viscous=np.asarray(seg_visc)[idx] + vwork,
        friction=np.asarray(seg_fric)[idx] + mu * np.abs(theta - np.asarray(seg_th0)[idx]),
        impact=np.asarray(seg_imp)[idx] + 0.0 * theta,
    )
    return ts, theta, omega, alpha, tuple(events), energies
