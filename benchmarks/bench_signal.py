"""Benchmark of the T-B signal chain (not a unit test): ``python benchmarks/bench_signal.py``.

Prints ms for envelope + bandwidth + storage time on a 240 Hz record of 120 s (target
≤ 15 ms), how it scales with the record length (10 s … 1000 s), and each bandwidth method.
Records are simulated linear viscous-plus-friction oscillators whose envelope lasts the
whole record (λ chosen per length), the worst case: the work is O(support log support).
"""

from __future__ import annotations

import time

import numpy as np

import tbexp
from tbexp.signal import envelope, rms_bandwidth, storage_time


def best_ms(func, repeat: int = 15) -> float:
    func()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.min(times))


def record(duration: float):
    lam = 6.0 / duration  # envelope² falls by e^{-6} over the record: support = record
    return tbexp.simulate("case1", 8.0, viscous=lam, friction=0.0, duration=duration, rate=240.0)


def main() -> None:
    print("T-B chain, 240 Hz, envelope lasting the whole record (best of 15)")
    print(f"{'length s':>9} {'samples':>8} {'envelope':>9} {'bw fft':>8} {'bw acorr':>9} {'storage':>8} {'total':>8}  (ms)")
    for duration in (10.0, 30.0, 120.0, 300.0, 1000.0):
        rec = record(duration)
        env = envelope(rec.t, rec.omega)
        t_env = best_ms(lambda: envelope(rec.t, rec.omega))
        t_fft = best_ms(lambda: rms_bandwidth(env, method="fft"))
        t_acf = best_ms(lambda: rms_bandwidth(env, method="autocorrelation"), repeat=5)
        t_st = best_ms(lambda: storage_time(env))

        def chain():
            e = envelope(rec.t, rec.omega)
            rms_bandwidth(e)
            storage_time(e)

        t_all = best_ms(chain)
        flag = "  <- target ≤ 15 ms" if duration == 120.0 else ""
        print(f"{duration:9.0f} {rec.t.size:8d} {t_env:9.2f} {t_fft:8.2f} {t_acf:9.2f} {t_st:8.3f} {t_all:8.2f}{flag}")
    print("\nShipped cases, 120 s at 240 Hz (the envelope support ends where it reaches zero)")
    for case, theta0 in (("case1", 6.0), ("case2", 11.2)):
        rec = tbexp.simulate(case, theta0, duration=120.0, rate=240.0)

        def chain():
            e = envelope(rec.t, rec.omega)
            rms_bandwidth(e)
            storage_time(e)

        e = envelope(rec.t, rec.omega)
        print(f"  {case} θ0={theta0:4.1f}°: support {e.t_end:6.1f} s, chain {best_ms(chain):6.2f} ms")


if __name__ == "__main__":
    main()
