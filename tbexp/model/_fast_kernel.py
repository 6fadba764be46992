"""The compiled core of the fast solver: DOP853 steps, dense output, events (numba).

Same method, step-size control and event semantics as the reference path
(:func:`tbexp.model.general.solve_general`: scipy's DOP853 with dense output), without
Python in the loop. The conservative torque is the stiffness term in closed form plus the
other terms' torque as a C² cubic spline on a uniform θ grid (see :mod:`tbexp.model.fast`).

Event codes: 0 velocity zero, 1 impact, 2 contact, 3 stick. Status codes: 0 done, 1 more
than ``max_events`` events, 2 the motion left the tabulated θ range, 3 step size underflow.
"""

from __future__ import annotations

import math

import numpy as np

from ..signal._jit import jit

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
EPS = 2.220446049250313e-16


@jit
def torque(th, stiff, w02, tab, lo, h_tab):
    """Static torque: −ω0² θ (stiff 0) or −ω0² sin θ (stiff 1), plus the tabulated terms."""
    tq = -w02 * th if stiff == 0 else -w02 * math.sin(th)
    n = tab.shape[0]
    if n > 0:
        u = (th - lo) / h_tab
        i = int(math.floor(u))
        if i < 0:
            i = 0
        elif i > n - 1:
            i = n - 1
        x = th - (lo + i * h_tab)
        tq += ((tab[i, 0] * x + tab[i, 1]) * x + tab[i, 2]) * x + tab[i, 3]
    return tq


@jit
def _rhs(th, v, s, lam, mu, stiff, w02, tab, lo, h_tab, out, j):
    out[j, 0] = v
    out[j, 1] = torque(th, stiff, w02, tab, lo, h_tab) - lam * v - mu * s
    out[j, 2] = lam * v * v


@jit
def _stages(K, A, y, h, first, stop, s, lam, mu, stiff, w02, tab, lo, h_tab):
    """Runge–Kutta stages K[first:stop] from the earlier ones (θ, θ' need them; the third
    component, the viscous work, never enters the right-hand side)."""
    for st in range(first, stop):
        d0 = 0.0
        d1 = 0.0
        for j in range(st):
            d0 += K[j, 0] * A[st, j]
            d1 += K[j, 1] * A[st, j]
        _rhs(y[0] + h * d0, y[1] + h * d1, s, lam, mu, stiff, w02, tab, lo, h_tab, K, st)


@jit
def _dense(F, y_old, x, c):
    """Component ``c`` of DOP853's 7th-order interpolant at x = (t − t_old)/h."""
    y = 0.0
    for i in range(7):
        y += F[6 - i, c]
        if i % 2 == 0:
            y *= x
        else:
            y *= 1.0 - x
    return y + y_old[c]


@jit
def _g(F, y_old, x, kind, s, thc, side):
    """Event function on the interpolant: s·θ' (velocity zero) or −side·(θ − θc) (barrier)."""
    if kind == 0:
        return s * _dense(F, y_old, x, 1)
    return -side * (_dense(F, y_old, x, 0) - thc)


@jit
def _root(F, y_old, kind, s, thc, side, h, t_old):
    """The crossing g = 0 in x ∈ (0, 1] (g(1) ≤ 0), bracketed (Illinois), to ~4 ulp in t."""
    xa = 0.0
    ga = _g(F, y_old, xa, kind, s, thc, side)
    if ga <= 0.0:  # the segment's first step: g(0) = 0; find where it is still positive
        xa = 0.5
        for _ in range(60):
            ga = _g(F, y_old, xa, kind, s, thc, side)
            if ga > 0.0:
                break
            xa *= 0.5
        if ga <= 0.0:
            return 0.0
    xb = 1.0
    gb = _g(F, y_old, xb, kind, s, thc, side)
    if gb == 0.0:
        return 1.0
    side_kept = 0
    tol = 4.0 * EPS * (abs(t_old) + abs(h)) / abs(h)
    for _ in range(200):
        xc = xb - gb * (xb - xa) / (gb - ga)
        if not (xa < xc < xb):
            xc = 0.5 * (xa + xb)
        gc = _g(F, y_old, xc, kind, s, thc, side)
        if gc == 0.0:
            return xc
        if gc > 0.0:
            xa, ga = xc, gc
            if side_kept == 1:
                gb *= 0.5
            side_kept = 1
        else:
            xb, gb = xc, gc
            if side_kept == -1:
                ga *= 0.5
            side_kept = -1
        if xb - xa <= tol:
            break
    return xb


@jit
def _initial_step(y, f, t0, t_bound, rtol, atol, s, lam, mu, stiff, w02, tab, lo, h_tab, K):
    """scipy's ``select_initial_step`` (Hairer, Nørsett & Wanner II.4), error order 7."""
    d0 = 0.0
    d1 = 0.0
    for c in range(3):
        sc = atol + abs(y[c]) * rtol
        d0 += (y[c] / sc) ** 2
        d1 += (f[c] / sc) ** 2
    d0 = math.sqrt(d0 / 3.0)
    d1 = math.sqrt(d1 / 3.0)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, t_bound - t0)
    _rhs(y[0] + h0 * f[0], y[1] + h0 * f[1], s, lam, mu, stiff, w02, tab, lo, h_tab, K, 15)
    d2 = 0.0
    for c in range(3):
        sc = atol + abs(y[c]) * rtol
        d2 += ((K[15, c] - f[c]) / sc) ** 2
    d2 = math.sqrt(d2 / 3.0) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, t_bound - t0)


@jit
def _fill(ts, k0, k1, F, y_old, t_old, h, s, th_seg, visc, fric, imp, mu,
          theta, omega, visc_s, fric_s, imp_s, sgn_s):
    for k in range(k0, k1):
        x = (ts[k] - t_old) / h
        th = _dense(F, y_old, x, 0)
        theta[k] = th
        omega[k] = _dense(F, y_old, x, 1)
        visc_s[k] = visc + _dense(F, y_old, x, 2)
        fric_s[k] = fric + mu * abs(th - th_seg)
        imp_s[k] = imp
        sgn_s[k] = s


@jit
def _push(ev, n_ev, kind, t, th, vb, va):
    if n_ev >= ev.shape[0]:
        new = np.empty((2 * ev.shape[0], 5))
        new[: ev.shape[0]] = ev
        ev = new
    ev[n_ev, 0] = kind
    ev[n_ev, 1] = t
    ev[n_ev, 2] = th
    ev[n_ev, 3] = vb
    ev[n_ev, 4] = va
    return ev


@jit
def solve(ts, t_stop, th0, v0, lam, mu, mu_stick, has_bar, thc, side, rest, chatter,  # noqa: C901 - one compiled event loop (numba compiles it whole)
          stiff, w02, tab, lo, h_tab, safe_lo, safe_hi, rtol, atol, max_events,
          A, B, C, E3, E5, D,
          theta, omega, visc_s, fric_s, imp_s, sgn_s):
    """Integrate the whole record; fills the sample arrays; returns (events, n_events, status, steps)."""
    n = ts.shape[0]
    K = np.empty((16, 3))
    F = np.empty((7, 3))
    y = np.empty(3)
    y_new = np.empty(3)
    f = np.empty(3)
    ev = np.empty((64, 5))
    n_ev = 0
    filled = 0
    t = 0.0
    th = th0
    v = v0
    fric = 0.0
    imp = 0.0
    visc = 0.0
    n_events = 0
    steps = 0
    status = 0
    while t < t_stop:
        if v == 0.0:
            tq = torque(th, stiff, w02, tab, lo, h_tab)
            at_barrier = has_bar and th == thc
            if abs(tq) <= mu_stick or (at_barrier and tq * side > 0):
                ev = _push(ev, n_ev, 3, t, th, 0.0, 0.0)
                n_ev += 1
                break
            s = 1.0 if tq > 0 else -1.0
        else:
            s = 1.0 if v > 0 else -1.0
        toward = has_bar and s == side
        th_seg = th
        # --- one segment: sgn(θ') = s until a velocity zero, a barrier hit or the end
        y[0] = th
        y[1] = v
        y[2] = 0.0
        _rhs(y[0], y[1], s, lam, mu, stiff, w02, tab, lo, h_tab, K, 0)
        for c in range(3):
            f[c] = K[0, c]
        h_abs = _initial_step(y, f, t, t_stop, rtol, atol, s, lam, mu, stiff, w02, tab, lo, h_tab, K)
        t_cur = t
        kind = -1
        x_ev = 1.0
        while True:
            min_step = 10.0 * abs(np.nextafter(t_cur, np.inf) - t_cur)
            if h_abs < min_step:
                h_abs = min_step
            rejected = False
            while True:
                if h_abs < min_step:
                    status = 3
                    break
                t_new = t_cur + h_abs
                if t_new > t_stop:
                    t_new = t_stop
                h = t_new - t_cur
                h_abs = h
                for c in range(3):
                    K[0, c] = f[c]
                _stages(K, A, y, h, 1, 12, s, lam, mu, stiff, w02, tab, lo, h_tab)
                for c in range(3):
                    acc = 0.0
                    for j in range(12):
                        acc += K[j, c] * B[j]
                    y_new[c] = y[c] + h * acc
                _rhs(y_new[0], y_new[1], s, lam, mu, stiff, w02, tab, lo, h_tab, K, 12)
                e5 = 0.0
                e3 = 0.0
                for c in range(3):
                    sc = atol + max(abs(y[c]), abs(y_new[c])) * rtol
                    a5 = 0.0
                    a3 = 0.0
                    for j in range(13):
                        a5 += K[j, c] * E5[j]
                        a3 += K[j, c] * E3[j]
                    e5 += (a5 / sc) ** 2
                    e3 += (a3 / sc) ** 2
                err = 0.0 if e5 == 0.0 and e3 == 0.0 else h * e5 / math.sqrt((e5 + 0.01 * e3) * 3.0)
                if err < 1.0:
                    factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** (-1.0 / 8.0))
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs *= factor
                    break
                h_abs *= max(MIN_FACTOR, SAFETY * err ** (-1.0 / 8.0))
                rejected = True
            if status != 0:
                break
            steps += 1
            # dense output: three extra stages, then the interpolant's coefficients
            _stages(K, A, y, h, 13, 16, s, lam, mu, stiff, w02, tab, lo, h_tab)
            for c in range(3):
                dy = y_new[c] - y[c]
                F[0, c] = dy
                F[1, c] = h * K[0, c] - dy
                F[2, c] = 2.0 * dy - h * (K[12, c] + K[0, c])
                for r in range(4):
                    acc = 0.0
                    for j in range(16):
                        acc += D[r, j] * K[j, c]
                    F[3 + r, c] = h * acc
            # events in this step: the earliest crossing wins (the barrier on a tie)
            if s * y_new[1] <= 0.0:
                kind = 0
                x_ev = _root(F, y, 0, s, thc, side, h, t_cur)
            if toward and -side * (y_new[0] - thc) <= 0.0:
                xb = _root(F, y, 1, s, thc, side, h, t_cur)
                if kind < 0 or xb <= x_ev:
                    kind = 1
                    x_ev = xb
            if kind >= 0:
                t_end = t_cur + x_ev * h
                k1 = filled
                while k1 < n and ts[k1] < t_end:
                    k1 += 1
                _fill(ts, filled, k1, F, y, t_cur, h, s, th_seg, visc, fric, imp, mu,
                      theta, omega, visc_s, fric_s, imp_s, sgn_s)
                filled = k1
                th_new = _dense(F, y, x_ev, 0)
                v_new = _dense(F, y, x_ev, 1)
                visc += _dense(F, y, x_ev, 2)
                break
            k1 = filled
            last = t_new >= t_stop
            while k1 < n and (ts[k1] < t_new or (last and ts[k1] <= t_new)):
                k1 += 1
            _fill(ts, filled, k1, F, y, t_cur, h, s, th_seg, visc, fric, imp, mu,
                  theta, omega, visc_s, fric_s, imp_s, sgn_s)
            filled = k1
            if y_new[0] < safe_lo or y_new[0] > safe_hi:
                status = 2
                break
            t_cur = t_new
            for c in range(3):
                y[c] = y_new[c]
                f[c] = K[12, c]
            if last:
                break
        if status != 0 or kind < 0:
            if kind < 0 and status == 0:
                t = t_stop
            break
        t = t_end
        if kind == 0:
            fric += mu * abs(th_new - th)
            th = th_new
            v = 0.0
            ev = _push(ev, n_ev, 0, t, th, 0.0, 0.0)
            n_ev += 1
        else:
            fric += mu * abs(thc - th)
            th = thc
            v_minus = v_new
            v_plus = -rest * v_minus
            imp += 0.5 * (v_minus * v_minus - v_plus * v_plus)
            ev = _push(ev, n_ev, 1, t, th, v_minus, v_plus)
            n_ev += 1
            if abs(v_plus) < chatter:
                imp += 0.5 * v_plus * v_plus
                ev = _push(ev, n_ev, 2, t, th, v_plus, 0.0)
                n_ev += 1
                v = 0.0
            else:
                v = v_plus
        n_events += 1
        if n_events > max_events:
            status = 1
            break
    if status == 0 and filled < n:  # rest (stick) or an event exactly at the record's end
        for k in range(filled, n):
            theta[k] = th
            omega[k] = v
            visc_s[k] = visc
            fric_s[k] = fric
            imp_s[k] = imp
            sgn_s[k] = 0.0
    return ev[:n_ev].copy(), status, steps, t


@jit
def sample_terms(theta, omega, sgn_s, lam, mu, stiff, w02, tab, ptab, lo, h_tab, v_lo, alpha, potential):
    """θ'' and the potential at the samples: closed-form stiffness plus the tables.

    ``ptab`` holds the quartic antiderivative of the torque spline (zero at ``lo``), so the
    tabulated terms' potential is ``v_lo − P(θ)``.
    """
    n_tab = tab.shape[0]
    for k in range(theta.shape[0]):
        th = theta[k]
        if stiff == 0:
            v = 0.5 * w02 * th * th
        else:
            sh = math.sin(0.5 * th)
            v = 2.0 * w02 * sh * sh
        if n_tab > 0:
            i = int(math.floor((th - lo) / h_tab))
            if i < 0:
                i = 0
            elif i > n_tab - 1:
                i = n_tab - 1
            x = th - (lo + i * h_tab)
            v += v_lo - ((((ptab[i, 0] * x + ptab[i, 1]) * x + ptab[i, 2]) * x + ptab[i, 3]) * x + ptab[i, 4])
        potential[k] = v
        if sgn_s[k] != 0.0:
            alpha[k] = -lam * omega[k] + torque(th, stiff, w02, tab, lo, h_tab) - mu * sgn_s[k]
        else:
            alpha[k] = 0.0
