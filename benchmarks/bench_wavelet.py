"""Wavelet benchmark: tbexp's wavelet spectrum and harmonic separation vs plain ``pywt.cwt``.

Run:  .venv/bin/python benchmarks/bench_wavelet.py [--repeat 3]

On 60 s records at 240 Hz (Case 1 at 15°, Case 2 at 11.2°), best of ``--repeat`` CPU times
(``time.process_time``), side by side in one run:

- ``plain pywt``: ``pywt.cwt(x, scales, wavelet, sampling_period=dt, method="fft")`` on the
  same scales, default precision — what a user would write (the baseline);
- ``pywt engine``: tbexp's ``engine="pywt"`` (pywt.cwt with its precision raised so the
  largest scale is resolved: the reference of the tests);
- ``fft engine``: tbexp's default, the same wavelet evaluated exactly in the frequency
  domain (one band-limited inverse FFT per scale).

Ratios are baseline / tbexp; the last columns are the largest differences between the two
tbexp engines (normalised magnitude; reconstruction relative to max |θ'|).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pywt

import tbexp
from tbexp.signal.harmonics import separate_harmonics
from tbexp.signal.wavelet import inverse_wavelet, wavelet_spectrum


def _best(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return best * 1e3, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    rows = []
    for case, angle in (("case1", 15.0), ("case2", 11.2)):
        rec = tbexp.simulate(case, angle, duration=60.0, rate=240.0)
        x = rec.omega
        scale = np.abs(x).max()
        for label, kw in (
            ("scalogram 0.05-20 Hz cmor1.5-1.0", {}),
            ("scalogram 0.2-4 Hz cmor10-1.0", {"wavelet": "cmor10-1.0", "fmin": 0.2, "fmax": 4.0}),
            ("separation spectrum 0.01-115 Hz cmor8-1.0", {"wavelet": "cmor8-1.0", "fmin": 0.01, "fmax": 115.0}),
        ):
            sf = wavelet_spectrum(rec.t, x, engine="fft", **kw)
            name = kw.get("wavelet", "cmor1.5-1.0")
            tb, _ = _best(lambda: pywt.cwt(x, sf.scales, name, sampling_period=rec.dt, method="fft"), args.repeat)
            tp, sp = _best(lambda: wavelet_spectrum(rec.t, x, engine="pywt", **kw), args.repeat)
            tf, sf = _best(lambda: wavelet_spectrum(rec.t, x, engine="fft", **kw), args.repeat)
            dmag = float(np.abs(sp.magnitude - sf.magnitude).max())
            drec = float(np.abs(inverse_wavelet(sp) - inverse_wavelet(sf)).max() / scale)
            rows.append((case, label, sf.frequencies.size, tb, tp, tf, dmag, drec))
        tp, hp = _best(lambda: separate_harmonics(rec.t, x, engine="pywt"), args.repeat)
        tf, hf = _best(lambda: separate_harmonics(rec.t, x, engine="fft"), args.repeat)
        sc = hf.spectrum
        tb, _ = _best(lambda: pywt.cwt(x, sc.scales, sc.wavelet, sampling_period=rec.dt, method="fft"), args.repeat)
        dcomp = float(np.abs(hp.components - hf.components).max() / scale)
        rows.append((case, "full harmonic separation (n=2)", sc.frequencies.size, tb, tp, tf, np.nan, dcomp))
    head = (f"{'case':6} {'what':42} {'scales':>6} | {'plain pywt':>10} {'pywt eng.':>9} {'fft eng.':>8} "
            f"{'plain/fft':>9} | {'max|dmag|':>9} {'max|dx|/max|x|':>14}   (CPU ms)")
    print(head)
    print("-" * len(head))
    for case, label, ns, tb, tp, tf, dmag, drec in rows:
        print(f"{case:6} {label:42} {ns:6d} | {tb:10.1f} {tp:9.1f} {tf:8.1f} {tb / tf:8.2f}× | "
              f"{dmag:9.2e} {drec:14.2e}")
    print("\n(the separation rows: plain pywt is the CWT alone; the tbexp columns include the ridge, "
          "the masks and the inverse transforms)")


if __name__ == "__main__":
    main()
