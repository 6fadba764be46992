"""Solver benchmark: ms per 120 s record at 240 Hz, exact vs scipy DOP853 vs the general solver.

Run:  .venv/bin/python benchmarks/bench_solvers.py [--repeat N]

Side by side in one run, for Case 1 at 15° and Case 2 at 11.2°:

- ``exact``: tbexp's closed-form event-driven solver;
- ``dop853``: what a user would write — scipy ``solve_ivp`` DOP853 at rtol 1e-10 (atol 1e-12),
  segment by segment with sgn(θ') fixed, restarted at velocity zeros and barrier hits found by
  solve_ivp's events, sampled from its dense output;
- ``general``: tbexp's general solver (DOP853 per segment, rtol 1e-11), also on Case 3 (6.9°).

Timing is best of N (default 7). Max |Δθ| is taken over the whole record. Goal (issue 2):
exact ≥ 50× faster than DOP853 at rtol 1e-10 while agreeing to ≤ 1e-9 rad.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

import tbexp
from tbexp.model import case_model


def dop853_reference(model, theta0, *, duration=120.0, rate=240.0, rtol=1e-10, atol=1e-12):
    """Straightforward segment-by-segment solve_ivp of eq. (5) with a one-sided barrier."""
    w02, lam, mu = model.omega0**2, model.damping, model.mu
    thc = model.barrier_angle
    side = model.barrier.side if model.barrier is not None else 0
    r = model.barrier.restitution if model.barrier is not None else 0.0
    ts = np.arange(int(math.floor(duration * rate + 1e-9)) + 1) / rate
    theta = np.empty(ts.size)
    t, th, v, k = 0.0, float(theta0), 0.0, 0
    while t < ts[-1]:
        if v == 0.0:
            if abs(w02 * th) <= mu:
                break
            s = -math.copysign(1.0, th)
        else:
            s = math.copysign(1.0, v)

        def rhs(_t, y, s=s):
            return [y[1], -lam * y[1] - w02 * y[0] - mu * s]

        def vzero(_t, y):
            return y[1]

        vzero.terminal, vzero.direction = True, -s
        evs = [vzero]
        if thc is not None and s == side:

            def hit(_t, y):
                return y[0] - thc

            hit.terminal, hit.direction = True, side
            evs.append(hit)
        sol = solve_ivp(rhs, (t, ts[-1]), [th, v], method="DOP853", rtol=rtol, atol=atol,
                        dense_output=True, events=evs)
        cands = [(te[0], i) for i, te in enumerate(sol.t_events) if te.size]
        t_end, which = min(cands) if cands else (sol.t[-1], None)
        k1 = int(np.searchsorted(ts, t_end, side="left")) if which is not None else ts.size
        theta[k:k1] = sol.sol(ts[k:k1])[0]
        k = k1
        if which is None:
            break
        y = sol.sol(t_end)
        t = float(t_end)
        if which == 0:
            th, v = float(y[0]), 0.0
        else:
            th, v = thc, -r * float(y[1])
    theta[k:] = th
    return ts, theta


def best_ms(fn, repeat):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return 1e3 * best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="best of N (default 7)")
    args = ap.parse_args(argv)
    n = args.repeat

    rows = []
    for case, th_deg in [("case1", 15.0), ("case2", 11.2), ("case3", 6.9)]:
        model = case_model(case)
        th0 = math.radians(th_deg)
        res = {}
        if model.is_linear:
            res["exact"] = best_ms(lambda: tbexp.simulate(case, th_deg, solver="exact").theta, n)
            res["dop853"] = best_ms(lambda: dop853_reference(model, th0)[1], max(3, n // 2))
        res["general"] = best_ms(lambda: tbexp.simulate(case, th_deg, solver="general").theta, max(3, n // 2))
        rows.append((case, th_deg, res))

    print(f"120 s at 240 Hz, best of {n} (DOP853/general: best of {max(3, n // 2)})\n")
    hdr = (f"{'case':6} {'θ0°':>5} | {'exact ms':>9} {'dop853 ms':>10} {'general ms':>10} | "
           f"{'dop/exact':>9} {'gen/exact':>9} | {'|Δθ| exact-dop':>14} {'|Δθ| exact-gen':>14}")
    print(hdr)
    print("-" * len(hdr))
    ok = True
    for case, th_deg, res in rows:
        g_ms, g_th = res["general"]
        if "exact" in res:
            e_ms, e_th = res["exact"]
            d_ms, d_th = res["dop853"]
            d_ed = float(np.max(np.abs(e_th - d_th)))
            d_eg = float(np.max(np.abs(e_th - g_th)))
            ok &= d_ms / e_ms >= 50 and d_ed <= 1e-9
            print(f"{case:6} {th_deg:5.1f} | {e_ms:9.2f} {d_ms:10.1f} {g_ms:10.1f} | "
                  f"{d_ms / e_ms:8.0f}× {g_ms / e_ms:8.0f}× | {d_ed:14.2e} {d_eg:14.2e}")
        else:
            print(f"{case:6} {th_deg:5.1f} | {'—':>9} {'—':>10} {g_ms:10.1f} | {'—':>9} {'—':>9} | "
                  f"{'—':>14} {'—':>14}")
    print(f"\ngoal (exact ≥ 50× faster than DOP853 rtol 1e-10, |Δθ| ≤ 1e-9 rad): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
