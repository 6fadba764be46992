"""Solver benchmark: CPU ms per 120 s record at 240 Hz, exact and fast vs DOP853, same run.

Run:  .venv/bin/python benchmarks/bench_solvers.py [--repeat N] [--quick]

Baselines (measured in this run, so the ratios do not depend on the machine's speed):

- Cases 1/2 (the exact closed-form solver): ``dop853`` is what a user would write — scipy
  ``solve_ivp`` DOP853 at rtol 1e-10 (atol 1e-12), segment by segment with sgn(θ') fixed,
  restarted at velocity zeros and barrier hits (:func:`dop853_reference`);
- Case 3 (the compiled fast solver): ``dop853`` is the reference path itself,
  ``tbexp.simulate(..., solver="dop853", rtol=1e-10, atol=1e-12)``; the fast path runs at its
  default tolerances (rtol 1e-11, atol 1e-13, those of the reference's own default).

Timing: best of N CPU times (``time.process_time``; default N = 5, DOP853 best of 2). Max
|Δθ| is over the whole record. Also printed: the fast path's first-call cost in a fresh
process (numba compiling, or loading its cache) and the one-off table build per new model.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import tbexp
from tbexp.model import case_model

CASE3_ANGLES = (1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6)
LINEAR = (("case1", 0.7), ("case1", 3.3), ("case1", 15.0), ("case2", 0.7), ("case2", 3.3), ("case2", 11.2))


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


def best_cpu_ms(fn, repeat):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return 1e3 * best, out


def first_call_ms() -> float:
    """CPU ms of the first fast-path solve in a fresh process (after importing tbexp)."""
    code = (
        "import time, tbexp\n"
        "t0 = time.process_time(); tbexp.simulate('case3', 6.9, solver='fast')\n"
        "print(1e3 * (time.process_time() - t0))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of N (default 5; DOP853: best of 2)")
    ap.add_argument("--quick", action="store_true", help="three Case 3 angles only")
    args = ap.parse_args(argv)
    n, nd = args.repeat, 2
    tbexp.simulate("case3", 6.9, duration=1.0)  # compile / load the cache outside the timings

    print(f"120 s at 240 Hz, CPU ms, best of {n} (DOP853 best of {nd})\n")
    hdr = f"{'case':6} {'θ0°':>5} | {'solver':6} {'ms':>7} | {'dop853 ms':>9} {'speed-up':>8} | {'max|Δθ| rad':>11}"
    print(hdr)
    print("-" * len(hdr))
    ratios = {"exact": [], "fast": []}
    worst = {"exact": 0.0, "fast": 0.0}
    for case, th_deg in LINEAR:
        model = case_model(case)
        e_ms, e_th = best_cpu_ms(lambda: tbexp.simulate(case, th_deg, solver="exact").theta, n)
        d_ms, d_th = best_cpu_ms(lambda: dop853_reference(model, math.radians(th_deg))[1], nd)
        d = float(np.max(np.abs(e_th - d_th)))
        ratios["exact"].append(d_ms / e_ms)
        worst["exact"] = max(worst["exact"], d)
        print(f"{case:6} {th_deg:5.1f} | {'exact':6} {e_ms:7.2f} | {d_ms:9.1f} {d_ms / e_ms:7.0f}× | {d:11.2e}")
    angles = (1.9, 4.6, 9.6) if args.quick else CASE3_ANGLES
    for th_deg in angles:
        f_ms, f_th = best_cpu_ms(lambda: tbexp.simulate("case3", th_deg, solver="fast").theta, n)
        d_ms, d_th = best_cpu_ms(
            lambda: tbexp.simulate("case3", th_deg, solver="dop853", rtol=1e-10, atol=1e-12).theta, nd)
        d = float(np.max(np.abs(f_th - d_th)))
        ratios["fast"].append(d_ms / f_ms)
        worst["fast"] = max(worst["fast"], d)
        print(f"{'case3':6} {th_deg:5.1f} | {'fast':6} {f_ms:7.2f} | {d_ms:9.1f} {d_ms / f_ms:7.0f}× | {d:11.2e}")

    # one-off costs of the fast path
    from tbexp.model.fast import torque_table

    m = case_model("case3").with_params(**{"magnets.strength": 3.7e-7})  # a model never tabulated
    t0 = time.process_time()
    torque_table(m, math.radians(-2.0), math.radians(11.0))
    table_ms = 1e3 * (time.process_time() - t0)
    first = first_call_ms()
    print()
    for k in ("exact", "fast"):
        r = ratios[k]
        print(f"{k:5} vs DOP853: speed-up {min(r):.0f}×–{max(r):.0f}× (median {np.median(r):.0f}×), "
              f"max |Δθ| {worst[k]:.1e} rad")
    print(f"fast path one-off costs: table for a new magnet model {table_ms:.1f} ms CPU; first solve in a "
          f"fresh process {first:.0f} ms CPU (numba loads its cache; compiling without a cache costs ~15 s CPU once)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
