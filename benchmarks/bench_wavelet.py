"""Benchmark: wavelet spectrum and harmonic separation of a 60 s, 240 Hz record.

Runs on one core (set OMP/MKL threads yourself if needed); prints a table of the best
of ``--repeat`` wall times for pywt's ``cwt(method="fft")`` and for the exact
frequency-domain engine (``engine="fft"``, band-limited inverse FFT per scale), with the
largest difference between the two (normalised magnitude, and the reconstruction
relative to max |θ'|).

    .venv/bin/python benchmarks/bench_wavelet.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import tbexp
from tbexp.signal.harmonics import separate_harmonics
from tbexp.signal.wavelet import inverse_wavelet, wavelet_spectrum


def _best(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3, out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rows = []
    for case, angle in (("case1", 15.0), ("case2", 11.2)):
        rec = tbexp.simulate(case, angle, duration=60.0, rate=240.0)
        x = rec.omega
        scale = np.abs(x).max()
        for label, kw in (
            ("scalogram 0.05-20 Hz cmor1.5-1.0", dict()),
            ("scalogram 0.2-4 Hz cmor10-1.0", dict(wavelet="cmor10-1.0", fmin=0.2, fmax=4.0)),
            ("separation spectrum 0.01-115 Hz cmor8-1.0", dict(wavelet="cmor8-1.0", fmin=0.01, fmax=115.0)),
        ):
            tp, sp = _best(lambda: wavelet_spectrum(rec.t, x, engine="pywt", **kw), args.repeat)
            tf, sf = _best(lambda: wavelet_spectrum(rec.t, x, engine="fft", **kw), args.repeat)
            dmag = float(np.abs(sp.magnitude - sf.magnitude).max())
            drec = float(np.abs(inverse_wavelet(sp) - inverse_wavelet(sf)).max() / scale)
            rows.append((case, label, sp.frequencies.size, tp, tf, dmag, drec))
        tp, hp = _best(lambda: separate_harmonics(rec.t, x, engine="pywt"), args.repeat)
        tf, hf = _best(lambda: separate_harmonics(rec.t, x, engine="fft"), args.repeat)
        dcomp = float(np.abs(hp.components - hf.components).max() / scale)
        rows.append((case, "full harmonic separation (n=2)", hf.spectrum.frequencies.size, tp, tf, np.nan, dcomp))
    head = f"{'case':6} {'what':44} {'scales':>6} {'pywt ms':>9} {'fft ms':>8} {'speed-up':>8} {'max|dmag|':>10} {'max|dx|/max|x|':>14}"
    print(head)
    print("-" * len(head))
    for case, label, ns, tp, tf, dmag, drec in rows:
        print(f"{case:6} {label:44} {ns:6d} {tp:9.1f} {tf:8.1f} {tp / tf:8.2f} {dmag:10.2e} {drec:14.2e}")


if __name__ == "__main__":
    main()
