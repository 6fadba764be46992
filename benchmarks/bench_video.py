"""Benchmark: tracking (``method="auto"`` and ``"paper"``) against pure decoding of the same file.

For each resolution (1080p and 540p by default) a 240 fps clip of Case 2 at 11.2° is
rendered (mp4v, the paper's white ball), then, side by side in one run and on the same
file, the CPU time (this process) of

- ``decode BGR``: ``cv2.VideoCapture.read`` of every frame (OpenCV's default: YUV → BGR);
- ``decode luma``: the same with ``CAP_PROP_CONVERT_RGB = 0`` (the Y plane only, what the
  ``auto`` tracker reads);
- ``track auto``: :func:`tbexp.sources.video.track_auto` (detection pass + tracking pass);
- ``track paper``: :func:`tbexp.sources.video.track_point` (appendix A3's window tracker).

It prints the ratios ``decode BGR / track`` (the issue's "tracks at ≥ 0.9× the rate of pure
decoding") and ``decode luma / track``. One decoder thread: stable on a shared machine.
Best of ``--repeat`` runs (CPU time), in alternation, so that load changes hit all alike.

Usage::

    .venv/bin/python benchmarks/bench_video.py [--seconds 10] [--repeat 3] [--sizes 1080,540]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import cv2

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import tbexp  # noqa: E402
from tbexp.sources import render_video  # noqa: E402
from tbexp.sources.video import track_auto, track_point  # noqa: E402

SIZES = {1080: (1920, 1080), 540: (960, 540)}


def decode(path: str, luma: bool) -> int:
    cap = cv2.VideoCapture(path, cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, 1])
    if luma:
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="clip length (s)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N (CPU time)")
    ap.add_argument("--sizes", default="1080,540", help="frame heights to measure (1080, 540)")
    args = ap.parse_args(argv)
    sim = tbexp.simulate("case2", 11.2, duration=args.seconds, rate=240.0)
    print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="tbexp-bench-") as tmp:
        for hgt in (int(s) for s in args.sizes.split(",")):
            w, h = SIZES[hgt]
            path = os.path.join(tmp, f"clip{hgt}.mp4")
            t0 = time.perf_counter()
            render_video(sim, path, scale_px_per_m=3900.0 * w / 1920, resolution=(w, h), seed=1)
            print(f"rendered {len(sim.t)} frames {w}x{h} @240 fps (mp4v) in {time.perf_counter() - t0:.0f} s")
            fns = {
                "decode BGR": lambda: decode(path, False),
                "decode luma": lambda: decode(path, True),
                "track auto": lambda: track_auto(path, decoder_threads=1).frames.size,
                "track paper": lambda: track_point(path, decoder_threads=1).x_px.size,
            }
            best = {k: float("inf") for k in fns}
            for _ in range(args.repeat):
                for name, fn in fns.items():
                    c0 = time.process_time()
                    n = fn()
                    best[name] = min(best[name], time.process_time() - c0)
                    assert n == len(sim.t), (name, n)
            rows.append((hgt, len(sim.t), best))
    print(f"\nload average at the end {os.getloadavg()[0]:.2f} (CPU time, best of {args.repeat}, 1 decoder thread)\n")
    print("| frames | measurement | CPU ms/frame | decode BGR / this | decode luma / this |")
    print("|---|---|---:|---:|---:|")
    for hgt, n, best in rows:
        for name, c in best.items():
            print(f"| {hgt}p × {n} | {name} | {1e3 * c / n:.3f} | {best['decode BGR'] / c:.3f} | "
                  f"{best['decode luma'] / c:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
