"""Benchmark: tracking (``method="auto"`` and ``"paper"``) against pure decoding of the same file.

Clips (rendered, or drawn, into a temporary folder at the start):

- ``white 1080p`` / ``white 540p``: 240 fps, Case 2 at 11.2°, the paper's white ball with its
  black point in front of the textured background, sensor noise (σ = 2 levels), lens blur
  (0.8 px) and motion blur (half the frame interval), mp4v;
- ``steel 540p``: the same with the steel ball (specular highlight, no point): issue 12's
  acceptance scenario (a), 240 fps, 960×540, steel ball with highlights, textured background;
- ``red 360p``: issue 12's scenario (b), as in ``tests/test_video_auto.py``: 30 fps, 640×360,
  Case 1 at 10°, a red ball in front of a white wall, the pivot out of the frame, H.264
  (crf 28, written with PyAV);
- ``phone 352p``: the independent hard clip of ``tests/test_video_realistic.py`` (640×352,
  30 fps, red ball on a string with its shadow, vignetting, clutter, flicker, noise, the
  ball dipping out of the frame at the bottom), drawn with plain OpenCV.

Side by side in one run and on the same file, the CPU time (this process, all its threads:
``time.process_time``) of

- ``decode``: the plain ``cv2.VideoCapture.read`` loop over every frame (OpenCV's default
  YUV → BGR), what a user pays to look at the clip at all: **the baseline**;
- ``decode luma``: the same with ``CAP_PROP_CONVERT_RGB = 0`` (the Y plane only, what the
  ``auto`` tracker reads);
- ``track auto``: :func:`tbexp.sources.video.track_auto` (detection pass + tracking pass);
- ``track paper``: :func:`tbexp.sources.video.track_point` (appendix A3's window tracker;
  white ball only, it needs the black point).

The ratio ``decode / track`` is the issue's "tracks at ≥ 0.9× the rate of pure decoding"
(machine-independent: both are measured on the same file in the same run). One decoder
thread (stable on a shared machine). ``--repeat`` runs, in alternation, so that load
changes hit all alike: the ratio is the median of each run's pair (the decoding, then this,
one right after the other), and its range over the runs is shown; ms/frame is the median.
After one untimed run of each: the numba kernels of the
silhouette centre and the one-place correlation are compiled (first use on a machine,
seconds) or loaded from numba's cache (every later process, ~0.15 s CPU) before the
timing, which so measures the per-frame cost (``--cold`` reports that once-per-process load).

``--kernels both`` also times ``track auto`` with the plain kernels (``TBEXP_VIDEO_KERNELS=plain``,
docs/performance.md): the switch holds for a whole process, so each repetition runs one child
process on the same file (its own untimed run first, then one timed) right after this
process's own repetition, and the table gives ``plain / compiled``, the median of the
repetitions' ratios. ``--kernels plain`` runs everything here on the plain path.

``--file`` adds your own recordings (any file OpenCV decodes; ``--clips ''`` for only
them): the same three measurements on each.

Usage::

    .venv/bin/python benchmarks/bench_video.py [--seconds 10] [--repeat 3] [--clips white1080,white540,steel540,red360,phone] [--cold]
    .venv/bin/python benchmarks/bench_video.py --clips '' --file my_pendulum.mp4
    .venv/bin/python benchmarks/bench_video.py --seconds 4 --clips red360,phone --kernels both
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import cv2

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)

import tbexp  # noqa: E402
from tbexp.sources import render_video  # noqa: E402
from tbexp.sources.render import BALLS  # noqa: E402
from tbexp.sources.video import track_auto, track_point  # noqa: E402

CLIPS = {  # name: (label, size, ball)
    "white1080": ("white 1080p", (1920, 1080), "white"),
    "white540": ("white 540p", (960, 540), "white"),
    "steel540": ("steel 540p", (960, 540), "steel"),
    "red360": ("red 360p h264", (640, 360), "red"),
    "phone": ("phone 352p", (640, 352), None),
}


def decode(path: str, luma: bool) -> int:
    cap = cv2.VideoCapture(path, cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, 1])
    if luma:
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


def cold_start() -> float:
    """CPU time (s) of the first silhouette-centre, one-place-correlation and climb calls of this process."""
    import numpy as np

    from tbexp.sources.video.locate import silhouette_centre
    from tbexp.sources.video.match import Matcher

    yy, xx = np.mgrid[0:61, 0:61]
    img = np.where((xx - 31.5) ** 2 + (yy - 28.0) ** 2 <= 144, 60.0, 220.0).astype(np.float32)
    c0 = time.process_time()
    silhouette_centre(img)
    matcher = Matcher(img[:15, :15].copy(), 1, img.shape)
    matcher.score_at(img.astype(np.uint8), 30.0, 30.0)
    matcher.near(img.astype(np.uint8), 30.0, 30.0, 3.0)
    return time.process_time() - c0


def make_clip(name: str, tmp: str, seconds: float) -> tuple[str, int]:
    """Write the clip; return its path and frame count."""
    label, (w, h), ball = CLIPS[name]
    path = os.path.join(tmp, f"{name}.mp4")
    if ball is None:
        sys.path.insert(0, os.path.join(ROOT, "tests"))
        from test_video_realistic import draw_clip

        return path, len(draw_clip(path, seconds=seconds))
    if ball == "red":
        sim = tbexp.simulate("case1", 10.0, duration=seconds, rate=960.0)
        out = render_video(sim, path, fps=30.0, codec="h264", crf=28, scale_px_per_m=700.0, resolution=(w, h),
                           background="wall", seed=5, **BALLS["red"])
        return path, out.n_frames
    sim = tbexp.simulate("case2", 11.2, duration=seconds, rate=240.0)
    out = render_video(sim, path, scale_px_per_m=3900.0 * w / 1920, resolution=(w, h), seed=1, **BALLS[ball])
    return path, out.n_frames


def plain_track_seconds(path: str) -> float:
    """CPU seconds of one ``track auto`` of ``path`` in a child process with the plain kernels (after its own untimed run)."""
    env = dict(os.environ, TBEXP_VIDEO_KERNELS="plain")
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--time-track", path], env=env, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.split()[-1])


def time_track(path: str) -> int:
    """The child of :func:`plain_track_seconds`: one untimed run, then print one timed run's CPU seconds."""
    from tbexp.sources.video import _switch

    track_auto(path, decoder_threads=1)
    c0 = time.process_time()
    track_auto(path, decoder_threads=1)
    print(_switch.KERNELS, time.process_time() - c0)
    return 0


def main(argv=None) -> int:  # noqa: C901 - one report, section by section
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="clip length (s)")
    ap.add_argument("--repeat", type=int, default=3, help="median of N (CPU time)")
    ap.add_argument("--clips", default=",".join(CLIPS), help="clips to measure: " + ", ".join(CLIPS))
    ap.add_argument("--cold", action="store_true", help="also report the first silhouette call's CPU time (numba cache load)")
    ap.add_argument("--file", action="append", default=[], help="also measure this video file (repeatable)")
    ap.add_argument("--kernels", choices=["compiled", "plain", "both"], default="compiled",
                    help="the video kernels (TBEXP_VIDEO_KERNELS); both: also time track auto with the plain ones")
    ap.add_argument("--time-track", metavar="PATH", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.time_track:
        return time_track(args.time_track)
    from tbexp.sources.video import _switch

    if args.kernels != "both" and _switch.KERNELS != args.kernels:
        print(f"--kernels {args.kernels}: set TBEXP_VIDEO_KERNELS={args.kernels} (read at import)", file=sys.stderr)
        return 2
    print(f"video kernels: {_switch.KERNELS}" + (" (and plain in child processes)" if args.kernels == "both" else ""))
    if args.cold:
        print(f"numba kernels loaded (or compiled) in {cold_start():.3f} s CPU")
    print(f"cpu count {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="tbexp-bench-") as tmp:
        todo = [(name, None) for name in args.clips.split(",") if name] + [(None, f) for f in args.file]
        for name, path in todo:
            if name is not None:
                t0 = time.perf_counter()
                path, n_frames = make_clip(name, tmp, args.seconds)
                label = CLIPS[name][0]
                print(f"{label}: {n_frames} frames written in {time.perf_counter() - t0:.0f} s", flush=True)
            else:
                label, n_frames = os.path.basename(path), decode(path, False)
                if not n_frames:
                    print(f"{path}: no frame decodes (not a video OpenCV can read): skipped", file=sys.stderr)
                    continue
            fns = {
                "decode": lambda p=path: decode(p, False),
                "decode luma": lambda p=path: decode(p, True),
                "track auto": lambda p=path: track_auto(p, decoder_threads=1).frames.size,
            }
            if name is not None and CLIPS[name][2] == "white":
                fns["track paper"] = lambda p=path: track_point(p, decoder_threads=1).x_px.size
            for fn in fns.values():  # warm-up, untimed: the file in the OS cache, numba's kernels loaded
                fn()
            times: dict[str, list[float]] = {k: [] for k in fns}
            if args.kernels == "both":
                times["track auto, plain kernels"] = []
            for _ in range(args.repeat):
                for key, fn in fns.items():
                    c0 = time.process_time()
                    fn()
                    times[key].append(time.process_time() - c0)
                if args.kernels == "both":
                    times["track auto, plain kernels"].append(plain_track_seconds(path))
            rows.append((label, n_frames, times))
    print(f"\nload average at the end {os.getloadavg()[0]:.2f} (CPU time, median of {args.repeat}, 1 decoder thread)\n")
    # the ratio of each repetition's pair (decoding, then this, one after the other: the same
    # load on the machine), the median over the repetitions and their range
    print("| clip | frames | measurement | CPU ms/frame | decode / this | range |")
    print("|---|---:|---|---:|---:|---|")
    for label, n, times in rows:
        for key, v in times.items():
            ratios = [d / c for d, c in zip(times["decode"], v, strict=True)]
            print(f"| {label} | {n} | {key} | {1e3 * statistics.median(v) / n:.3f} | {statistics.median(ratios):.3f} "
                  f"| {min(ratios):.2f}–{max(ratios):.2f} |")
        if "track auto, plain kernels" in times:
            slow = [p / c for p, c in zip(times["track auto, plain kernels"], times["track auto"], strict=True)]
            print(f"| {label} | {n} | plain / compiled kernels (track auto) | | {statistics.median(slow):.2f} "
                  f"| {min(slow):.2f}–{max(slow):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
