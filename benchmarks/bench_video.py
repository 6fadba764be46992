"""Benchmark: decoding alone vs decoding + tracking, and parallel tracking of several videos.

Renders a 1080p, 240 fps clip of Case 2 at 11.2° (a few seconds, mp4v) into a temporary
folder, then measures

- frames/s of ``cv2.VideoCapture.read`` alone (decoding, BGR frames);
- frames/s of :func:`tbexp.sources.track_video` (decoding + window tracking + ball fits +
  calibration + the differentiation chain), everything automatic;
- their ratio (goal ≥ 0.9: tracking nearly free next to decoding);
- the wall time of tracking ``--videos`` clips one after the other and in ``--workers``
  parallel processes (one decoder thread each), and the speed-up.

The single-clip timings are given with one decoder thread (stable on a shared machine)
and with OpenCV's default (FFmpeg may decode on several threads when cores are free).

Usage::

    .venv/bin/python benchmarks/bench_video.py [--seconds 3] [--videos 4] [--workers 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

import cv2

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

import tbexp  # noqa: E402
from tbexp.sources import render_video, track_video  # noqa: E402


THREADS: int | None = None  # decoder threads (None: OpenCV's default)


def decode_only(path: str) -> int:
    if THREADS is None:
        cap = cv2.VideoCapture(path)
    else:
        cap = cv2.VideoCapture(path, cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, THREADS])
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return n


def track(path: str) -> int:
    return len(track_video(path, decoder_threads=THREADS).t)


def track_1thread(path: str) -> int:
    return len(track_video(path, decoder_threads=1).t)


def best_of(fn, path: str, repeat: int) -> tuple[float, float, int]:
    """Best wall time and best CPU time (this process) of ``repeat`` runs, and the frames."""
    best, best_cpu, n = float("inf"), float("inf"), 0
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        n = fn(path)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best, best_cpu, n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="clip length (s)")
    ap.add_argument("--videos", type=int, default=4, help="clips for the parallel measurement")
    ap.add_argument("--workers", type=int, default=2, help="parallel processes")
    ap.add_argument("--repeat", type=int, default=3, help="best of N for the single-clip timings")
    args = ap.parse_args(argv)
    global THREADS

    with tempfile.TemporaryDirectory(prefix="tbexp-bench-") as tmp:
        sim = tbexp.simulate("case2", 11.2, duration=args.seconds, rate=240.0)
        t0 = time.perf_counter()
        clips = []
        for i in range(args.videos):
            path = os.path.join(tmp, f"clip{i}.mp4")
            render_video(sim, path, scale_px_per_m=3900.0, resolution=(1920, 1080), seed=i)
            clips.append(path)
        t_render = time.perf_counter() - t0
        n_frames = len(sim.t)
        print(f"rendered {args.videos} clips of {n_frames} frames 1920x1080 @240 fps (mp4v) in {t_render:.1f} s "
              f"({t_render / (args.videos * n_frames) * 1e3:.1f} ms/frame)")
        print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")

        for threads in (1, None):
            THREADS = threads
            t_dec, c_dec, n = best_of(decode_only, clips[0], args.repeat)
            t_trk, c_trk, n2 = best_of(track, clips[0], args.repeat)
            assert n == n2 == n_frames, (n, n2, n_frames)
            label = "1 decoder thread" if threads == 1 else "OpenCV's default decoder threads"
            print(f"\n{label} (load average {os.getloadavg()[0]:.2f})")
            print("| measurement            | frames/s (wall) | frames/s (CPU) | CPU ms/frame |")
            print("|------------------------|----------------:|---------------:|-------------:|")
            print(f"| decode only            | {n / t_dec:15.1f} | {n / c_dec:14.1f} | {1e3 * c_dec / n:12.3f} |")
            print(f"| decode + track_video   | {n / t_trk:15.1f} | {n / c_trk:14.1f} | {1e3 * c_trk / n:12.3f} |")
            print(f"| ratio track / decode   | {t_dec / t_trk:15.3f} | {c_dec / c_trk:14.3f} |              |")

        print(f"\nload average before the parallel run {os.getloadavg()[0]:.2f} (other jobs on the machine share the cores)")
        t0 = time.perf_counter()
        for c in clips:
            track_1thread(c)
        t_seq = time.perf_counter() - t0
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            list(pool.map(track_1thread, clips))
        t_par = time.perf_counter() - t0
        total = args.videos * n_frames
        print()
        print(f"| {args.videos} clips tracked          | wall s | frames/s |")
        print("|--------------------------|-------:|---------:|")
        print(f"| one after the other      | {t_seq:6.2f} | {total / t_seq:8.1f} |")
        print(f"| {args.workers} processes              | {t_par:6.2f} | {total / t_par:8.1f} |")
        print(f"| speed-up                 | {t_seq / t_par:6.2f} |          |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
