"""Analysis benchmark: ``tbexp.analyze`` CPU per sample and peak memory vs the record's length.

Run:  .venv/bin/python benchmarks/bench_signal.py [--quick]

Records: Case 1 with μ = 0 and λ = 6/T for a record of T seconds (⟨θ'⟩² falls by e^{-6}
over the record), so the envelope lasts the whole record and its support (the record plus
the extrapolation to its zero, about T/3) grows with T: the worst case for the analysis.
For each length at 240 and 960 Hz: CPU time of ``tbexp.analyze`` (best of N,
``time.process_time``), per record sample, relative to the smallest; extra peak memory of
one analysis (``tracemalloc``, numpy's allocations included) per record sample and as a
multiple of the record's own arrays (t, θ, θ', θ'' and the five energy arrays: 72 B/sample).

Then the cost of the envelope's extrapolation: a Case 1 record cut at 30 s (the pendulum
moves until 134 s; the envelope is extrapolated to about that), per record sample and per
sample of the envelope's support; and the T-B chain (envelope, bandwidth, storage time) on
the shipped Cases 1 and 2 at 120 s.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

import tbexp
from tbexp.signal import envelope, rms_bandwidth, storage_time

LENGTHS = (30.0, 120.0, 480.0, 1920.0)


def best_cpu(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def peak_bytes(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def record_bytes(rec) -> int:
    arrays = [rec.t, rec.theta, rec.omega, rec.alpha]
    if rec.energies is not None:
        en = rec.energies
        arrays += [en.kinetic, en.potential, en.viscous, en.friction, en.impact]
    return sum(a.nbytes for a in arrays)


def chain(rec):
    e = envelope(rec.t, rec.omega)
    rms_bandwidth(e)
    storage_time(e)
    return e


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="up to 480 s only")
    ap.add_argument("--repeat", type=int, default=5, help="best of N CPU times (default 5)")
    args = ap.parse_args(argv)
    lengths = LENGTHS[:-1] if args.quick else LENGTHS
    tbexp.analyze(tbexp.simulate("case1", 8.0, duration=30.0))  # imports, numba cache

    print("tbexp.analyze on Case 1 (μ = 0, λ = 6/T): the envelope lasts the whole record")
    hdr = (f"{'rate Hz':>7} {'length s':>8} {'samples':>8} {'support':>8} | {'CPU ms':>8} {'ns/sample':>9} "
           f"{'rel.':>5} | {'peak MB':>8} {'B/sample':>8} {'× record':>8}")
    print(hdr)
    print("-" * len(hdr))
    rows = []
    for rate in (240.0, 960.0):
        for duration in lengths:
            rec = tbexp.simulate("case1", 8.0, viscous=6.0 / duration, friction=0.0,
                                 duration=duration, rate=rate)
            n = rec.t.size
            support = envelope(rec.t, rec.omega).t.size
            cpu = best_cpu(lambda: tbexp.analyze(rec), args.repeat)
            peak = peak_bytes(lambda: tbexp.analyze(rec))
            rows.append((rate, duration, n, support, cpu, peak, record_bytes(rec)))
    per_sample = [r[4] / r[2] for r in rows]
    for (rate, duration, n, support, cpu, peak, rb), ps in zip(rows, per_sample, strict=False):
        print(f"{rate:7.0f} {duration:8.0f} {n:8d} {support / n:7.2f}× | {1e3 * cpu:8.1f} "
              f"{1e9 * ps:9.0f} {ps / min(per_sample):5.2f} | {peak / 1e6:8.1f} "
              f"{peak / n:8.1f} {peak / rb:8.2f}")
    spread = max(per_sample) / min(per_sample)
    print(f"\nCPU per sample: max/min = {spread:.2f} over {lengths[0]:.0f}–{lengths[-1]:.0f} s at 240 and 960 Hz")

    print("\nThe envelope's extrapolation to its zero: Case 1 (default μ) cut at 30 s vs the whole 150 s")
    for duration in (30.0, 150.0):
        rec = tbexp.simulate("case1", 8.0, duration=duration)
        e = envelope(rec.t, rec.omega)
        cpu = best_cpu(lambda: tbexp.analyze(rec), args.repeat)
        print(f"  {duration:5.0f} s record: envelope support {e.t_end:6.1f} s ({e.t.size} samples); "
              f"{1e3 * cpu:6.1f} ms, {1e9 * cpu / rec.t.size:5.0f} ns per record sample, "
              f"{1e9 * cpu / e.t.size:4.0f} ns per support sample")

    print("\nT-B chain (envelope + bandwidth + storage time), shipped cases, 120 s at 240 Hz")
    for case, theta0 in (("case1", 6.0), ("case1", 15.0), ("case2", 11.2)):
        rec = tbexp.simulate(case, theta0, duration=120.0, rate=240.0)
        cpu = best_cpu(lambda: chain(rec), 5)
        print(f"  {case} θ0 = {theta0:4.1f}°: support {chain(rec).t_end:6.1f} s, chain {1e3 * cpu:6.2f} ms CPU")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
