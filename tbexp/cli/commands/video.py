"""Command line: ``tbexp track`` (a video → the angle time series) and ``tbexp render``.

::

    tbexp track clip.mp4 [--method auto|paper] [--length 1.168] [--overlay out.mp4]
                         [--sheet sheet.png] [--out clip.csv]
    tbexp track FOLDER [--report report.csv]   (every clip of the folder, one row per clip)
    tbexp render clip.mp4 --case case2 --theta0 11.2 --duration 20 [--fps 240 ...]
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ...model.apparatus import BALL_DIAMETER, LENGTH

__all__ = ["main", "VIDEO_SUFFIXES", "REPORT_COLUMNS", "report_row"]

#: File name endings of the clips a folder run tracks (case-insensitive).
VIDEO_SUFFIXES = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".webm", ".mts", ".m2ts", ".mpg", ".mpeg", ".wmv")
#: The columns of ``tbexp track FOLDER --report report.csv``.
REPORT_COLUMNS = ("file", "status", "frames", "frames_decoded", "frames_header", "fps", "fps_header", "container", "candidates",
                  "camera_motion", "confidence_median", "confidence_min", "period_s", "amplitude_deg", "pivot_px",
                  "arm_px", "error")


def _pair(text: str) -> tuple[float, float]:
    parts = text.replace("x", ",").split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers 'X,Y', got {text!r}")
    return float(parts[0]), float(parts[1])


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tbexp", description="track or render pendulum videos")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("track", help="track a video and print / write the angle time series")
    p.add_argument("path", help="the video file, or a folder: every clip in it (see --report)")
    p.add_argument("--report", default=None, metavar="REPORT.csv",
                   help="folder: write one row per clip (frames, fps found vs header, container findings, "
                        "candidates, camera motion, confidence, period, or the error)")
    p.add_argument("--method", choices=("auto", "paper"), default="auto",
                   help="auto: any recording, no hints (default); paper: appendix A3 (white ball, black point)")
    p.add_argument("--fps", type=float, default=None, help="capture frame rate (Hz); default the file's")
    p.add_argument("--confirm-fps", action="store_true", help="accept an --fps that differs from the file's")
    p.add_argument("--length", type=float, default=None,
                   help="pivot to ball centre (m); auto: gives the scale; paper: default 1.168 m")
    p.add_argument("--scale", type=float, default=None, help="pixel scale (px/m); default measured")
    p.add_argument("--ball-diameter", type=float, default=None,
                   help="ball diameter (m); auto: scale from the bob's size; paper: default 0.0508 m")
    p.add_argument("--rest", type=_pair, default=None, metavar="X,Y", help="rest point (px)")
    p.add_argument("--pivot", type=_pair, default=None, metavar="X,Y", help="pivot (px)")
    p.add_argument("--rest-mode", default="auto", choices=("auto", "settled", "symmetry", "vertical", "arc"),
                   help="how to find the zero of the angle (auto: settled end, else swing symmetry, else vertical)")
    p.add_argument("--start", type=_pair, default=None, metavar="X,Y",
                   help="the bob in its first frame (px): a hint (auto) or the start point (paper)")
    p.add_argument("--bob", type=int, default=None, metavar="N",
                   help="auto: of several movers (listed by tbexp track), track candidate N (from 1)")
    p.add_argument("--window", type=int, default=60, help="paper: tracking window side (px)")
    p.add_argument("--sigma", type=float, default=2.0, help="paper: smoothing sigma (px)")
    p.add_argument("--cutoff", type=float, default=10.0, help="low-pass cut-off for theta' (Hz)")
    p.add_argument("--mirror", action="store_true", help="positive angles to the image left")
    p.add_argument("--out", default=None, help="write t (s), theta (rad), omega (rad/s), alpha (rad/s^2) to csv")
    p.add_argument("--overlay", default=None, metavar="OUT.mp4",
                   help="auto: write the clip with the tracked point, fitted circle and pivot drawn on it")
    p.add_argument("--sheet", default=None, metavar="OUT.png",
                   help="auto: write the contact sheet (frames with the track, theta(t) with confidence)")

    r = sub.add_parser("render", help="render a simulated release into a synthetic video")
    r.add_argument("path", help="output video (.mp4 for mp4v/h264/hevc, .avi for MJPG)")
    r.add_argument("--case", default="case2")
    r.add_argument("--theta0", type=float, default=11.2, help="release angle (deg)")
    r.add_argument("--duration", type=float, default=20.0, help="seconds")
    r.add_argument("--fps", type=float, default=240.0, help="frame rate (Hz)")
    r.add_argument("--jitter", type=float, default=0.0, help="variable frame timing: +-fraction of the interval")
    r.add_argument("--scale", type=float, default=None, help="pixel scale (px/m)")
    r.add_argument("--resolution", type=_pair, default=(1920, 1080), metavar="WxH", help="frame size (px)")
    r.add_argument("--noise", type=float, default=2.0, help="sensor noise (gray levels, std)")
    r.add_argument("--codec", default="auto",
                   help="auto (h264 if PyAV is installed, else mp4v), mp4v, MJPG (OpenCV) or h264, hevc (PyAV)")
    r.add_argument("--ball", default="white", help="white (with the black point), steel, red, or B,G,R")
    r.add_argument("--background", default="texture", help="texture, clutter, wall, gradient or a gray level")
    r.add_argument("--flicker", type=_pair, default=None, metavar="AMP,HZ", help="lighting flicker (fraction, Hz)")
    r.add_argument("--rotation", type=int, default=0, choices=(0, 90, 180, 270), help="rotation metadata (deg)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                   help="a progress bar on stderr (frames drawn)")
    return parser


def _options(args) -> dict:
    opts = {"method": args.method, "fps": args.fps, "confirm_fps": args.confirm_fps, "scale_px_per_m": args.scale,
            "rest_px": args.rest, "pivot_px": args.pivot, "start_px": args.start, "cutoff": args.cutoff,
            "mirror": args.mirror}
    if args.method == "paper":
        opts.update(window=args.window, sigma=args.sigma, length=args.length or LENGTH,
                    ball_diameter=args.ball_diameter or BALL_DIAMETER, rest=args.rest_mode if args.rest_mode != "symmetry" else "auto")
    else:
        if args.bob is not None:
            opts["bob"] = args.bob
        opts.update(length=args.length, ball_diameter=args.ball_diameter,
                    rest=args.rest_mode if args.rest_mode != "arc" else "auto", figures=bool(args.sheet))
    return opts


def _count(value) -> str:
    """A report cell for a count or a list of things (their number)."""
    if value is None:
        return ""
    return str(len(value)) if isinstance(value, (list, tuple)) else str(value)


def _fmt(v: float, digits: int = 6) -> str:
    return "" if v is None or not math.isfinite(float(v)) else f"{float(v):.{digits}g}"


def report_row(name: str, rec=None, error: BaseException | None = None, stream=None) -> dict[str, str]:
    """One row of the folder report (:data:`REPORT_COLUMNS`): the tracked record's numbers, or the error.

    ``candidates`` and ``camera_motion`` are filled when the tracker reports them
    (``meta["quality"]``); a failed clip's row keeps the error's one line, and what its
    frames are (``stream``, :func:`~.io.inspect_stream`) if they could be decoded.
    """
    row = dict.fromkeys(REPORT_COLUMNS, "")
    row["file"] = name
    if rec is None:
        row["status"] = "failed"
        row["error"] = " ".join(str(error).split())
        if stream is not None:
            row["frames_decoded"] = str(stream.frames - stream.repeats)
            row["frames_header"] = str(stream.header_frames)
            row["fps"] = _fmt(stream.content_fps)
            row["fps_header"] = _fmt(stream.header_fps)
            row["container"] = " | ".join(stream.findings)
        return row
    mt = rec.meta
    q = mt.get("quality", {})
    row["status"] = "tracked"
    row["frames"] = str(mt["n_frames"])
    if q.get("frames_decoded", -1) >= 0:
        row["frames_decoded"] = str(q["frames_decoded"] - q.get("repeated_frames_dropped", 0))
    row["frames_header"] = str(q.get("frames_header", ""))
    row["fps"] = _fmt(q.get("fps_found", mt["rate"]))
    row["fps_header"] = _fmt(q.get("fps_header", mt.get("fps_file", float("nan"))))
    row["container"] = " | ".join(q.get("container", []))
    row["candidates"] = _count(q.get("candidates", mt.get("candidates")))
    motion = q.get("camera_motion", mt.get("camera_motion"))
    row["camera_motion"] = "" if motion is None else str(motion)
    if "median_confidence" in q:
        row["confidence_median"] = _fmt(q["median_confidence"], 3)
        row["confidence_min"] = _fmt(q["min_confidence"], 3)
    row["period_s"] = _fmt(mt.get("period", float("nan")))
    row["amplitude_deg"] = _fmt(float(np.degrees(np.max(np.abs(rec.theta)))), 4)
    if mt.get("pivot_px") is not None:
        row["pivot_px"] = f"{mt['pivot_px'][0]:.1f},{mt['pivot_px'][1]:.1f}"
    if mt.get("arm_px") is not None:
        row["arm_px"] = _fmt(mt["arm_px"], 5)
    return row


def _stream_or_none(path: str):
    """What a clip's frames are (:func:`~.io.inspect_stream`), ``None`` if they do not decode."""
    from ...sources.video.io import inspect_stream

    try:
        return inspect_stream(path)
    except (ValueError, OSError):
        return None


def _track_folder(args) -> int:
    """Every clip of the folder ``args.path``: one line each, one report row each; 1 if any failed."""
    from ...sources.errors import VideoError
    from ...sources.video.api import track_video

    folder = args.path
    clips = sorted(f for f in os.listdir(folder) if f.lower().endswith(VIDEO_SUFFIXES)
                   and os.path.isfile(os.path.join(folder, f)))
    if not clips:
        raise VideoError(f"no video clips ({', '.join(VIDEO_SUFFIXES)}) in the folder", path=folder)
    if args.out or args.overlay or args.sheet:
        raise ValueError("--out, --overlay and --sheet take one clip, not a folder (use --report)")
    opts = _options(args)
    opts.pop("figures", None)
    rows = []
    for name in clips:
        path = os.path.join(folder, name)
        try:
            rec = track_video(path, figures=False, **opts) if args.method == "auto" else track_video(path, **opts)
        except Exception as exc:  # noqa: BLE001 - a failing clip never stops the others
            if os.environ.get("TBEXP_DEBUG"):
                raise
            if not isinstance(exc, (ValueError, OSError)):  # not a refusal: a fault, named as such
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            rows.append(report_row(name, error=exc, stream=_stream_or_none(path)))
            print(f"{name}: failed: {rows[-1]['error']}")
            continue
        row = report_row(name, rec)
        rows.append(row)
        print(f"{name}: {row['frames']} frames at {row['fps']} fps (header {row['fps_header']}), period "
              f"{row['period_s']} s, confidence {row['confidence_median'] or '-'}")
        for line in rec.meta.get("quality", {}).get("container", []):
            print(f"  container: {line}")
    n_bad = sum(r["status"] != "tracked" for r in rows)
    if args.report:
        with open(args.report, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=REPORT_COLUMNS)
            w.writeheader()
            w.writerows(rows)
        print(f"wrote {args.report}")
    print(f"{len(rows) - n_bad} of {len(rows)} clips tracked" + (f", {n_bad} failed" if n_bad else ""))
    return 1 if n_bad else 0


def _track(args) -> int:
    from ...sources.video.api import track_video

    if os.path.isdir(args.path):
        return _track_folder(args)
    if args.report:
        raise ValueError("--report takes a folder of clips, not one clip")
    rec = track_video(args.path, **_options(args))
    mt = rec.meta
    print(f"{mt['path']}: {mt['n_frames']} frames at {mt['rate']:g} Hz ({mt['method']})")
    scale = mt["scale_px_per_m"]
    print(f"  scale {scale:.2f} px/m ({mt['scale_method']}), " if scale else "  scale unknown, ", end="")
    print(f"rest point ({mt['rest_px'][0]:.2f}, {mt['rest_px'][1]:.2f}) px ({mt['rest_method']})")
    if scale and str(mt["scale_method"]).startswith("small-amplitude period"):
        # the arm in px over the length a free pendulum of that period has: wrong when the swing is not free
        print(f"  (the scale is the arm, {mt.get('arm_px', float('nan')):.1f} px, over the length of a free pendulum "
              "with the measured period: impacts on a barrier (Case 2) shorten the period and make the scale "
              "too large, magnets (Case 3) change it too; give --length (m, pivot to ball centre) or --scale "
              f"(px/m) for such a clip: with the paper's {LENGTH:g} m it is "
              f"{mt.get('arm_px', float('nan')) / LENGTH:.2f} px/m)")
    print(f"  theta from {np.degrees(rec.theta.min()):.3f} to {np.degrees(rec.theta.max()):.3f} deg")
    if mt["method"] == "auto":
        q = mt["quality"]
        print(f"  pivot ({mt['pivot_px'][0]:.1f}, {mt['pivot_px'][1]:.1f}) px, arm {mt['arm_px']:.1f} px "
              f"({q['arc_method']}, rms {q['arc_rms_px']:.3f} px), period {mt['period']:.4f} s")
        for j, c in enumerate(q["candidates"]):
            per = f", period {c['period_frames'] / mt['rate']:.3f} s" if np.isfinite(c["period_frames"]) else ""
            print(f"  candidate {j + 1}{' (tracked)' if j + 1 == q['bob'] else ''}: near ({c['start_px'][0]:.0f}, "
                  f"{c['start_px'][1]:.0f}) px, pivot ({c['pivot_px'][0]:.0f}, {c['pivot_px'][1]:.0f}) px, arm "
                  f"{c['arm_px']:.0f} px, swing {c['swing_px']:.0f} px{per}{'' if c['pendulum'] else ' (not a pendulum)'}")
        if q["bob_choice"]:
            print(f"  tracking {q['bob_choice']}")
        if q["camera_followed"]:
            print(f"  the camera moves: up to {q['camera_shift_px']:.1f} px, followed on the static background "
                  "(the angle is in the scene's frame)")
        print(f"  confidence min {q['min_confidence']:.2f} median {q['median_confidence']:.2f}, "
              f"{q['interpolated_frames']} frames interpolated, {q['redetected_frames']} re-detected, "
              f"variable frame rate: {'yes (resampled)' if q['variable_frame_rate'] else 'no'}")
        for line in q.get("container", []):
            print(f"  container: {line}")
        if q.get("full_rotations"):
            frames = ", ".join(str(k) for k in q["full_rotation_frames"][:8]) + (" …" if q["full_rotations"] > 8 else "")
            print(f"  {q['full_rotations']} full rotation(s): over the top at frame(s) {frames}; theta is unwrapped "
                  f"(past ±180 deg), period from the {q['period_kind']}")
        if args.sheet:
            with open(args.sheet, "wb") as fh:
                fh.write(mt["figures"]["video_track.png"])
            print(f"  wrote {args.sheet}")
        if args.overlay:
            from ...sources.video.overlay import write_overlay

            print(f"  wrote {write_overlay(rec, args.overlay)}")
    else:
        print(f"  min contrast {mt['tracking_min_contrast']:.1f}")
    if args.out:
        from ...sources.csvfile import write_csv_record

        write_csv_record(rec, args.out)
        print(f"  wrote {args.out}")
    return 0


def _render(args) -> None:
    from ...model.simulate import simulate
    from ...sources.render import BALLS, DEFAULT_SCALE_PX_PER_M, jittered_times, render_video

    rec = simulate(args.case, args.theta0, duration=args.duration, rate=max(args.fps, 240.0))
    ball: dict[str, Any] = (dict(BALLS[args.ball]) if args.ball in BALLS
                            else {**BALLS["white"], "ball_color": _bgr(args.ball), "point_diameter": 0.0})
    times = jittered_times(args.duration, args.fps, args.jitter, seed=args.seed) if args.jitter else None
    bg = float(args.background) if args.background.replace(".", "", 1).isdigit() else args.background
    codec = _default_codec() if args.codec == "auto" else args.codec
    bar = None
    if args.progress:  # frames drawn, on stderr (a live bar on a terminal, a line every few seconds otherwise)
        from tqdm.auto import tqdm

        # the file's name, not its path: where tqdm takes the line as 80 columns (4.66 off a terminal),
        # a long path cut the frame count off the line; the path is in the "wrote" line after
        bar = tqdm(total=None, desc=f"rendering {os.path.basename(args.path)}", unit="frame", file=sys.stderr,
                   mininterval=1.0, leave=False)

    try:
        out = render_video(
            rec, args.path, scale_px_per_m=args.scale or DEFAULT_SCALE_PX_PER_M,
            resolution=(int(args.resolution[0]), int(args.resolution[1])), fps=args.fps, frame_times=times,
            noise=args.noise, codec=codec, background=bg, flicker=args.flicker, rotation=args.rotation,
            seed=args.seed, progress=_bar_progress(bar) if bar is not None else None, **ball,
        )
    finally:
        if bar is not None:
            bar.close()
    print(f"wrote {out.path}: {out.n_frames} frames {out.resolution[0]}x{out.resolution[1]} at {out.fps:g} Hz, "
          f"scale {out.scale_px_per_m:g} px/m, rest point ({out.rest_px[0]:.2f}, {out.rest_px[1]:.2f}) px, "
          f"{os.path.getsize(out.path) / 1e6:.1f} MB ({codec})")


def _bar_progress(bar: Any) -> Callable[[int, int], None]:
    """render_video's ``progress(done, total)`` on a tqdm bar (its total set on the first call)."""

    def progress(done: int, total: int) -> None:
        if bar.total is None:
            bar.reset(total=total)
        bar.update(done - bar.n)

    return progress


def _default_codec() -> str:
    """H.264 when PyAV is installed (~35x smaller than mp4v for the same frames: 0.2 vs 7.5 MB for 2 s of the
    default 1920x1080, 240 fps clip), else OpenCV's mp4v."""
    try:
        import av  # noqa: F401
    except ImportError:
        return "mp4v"
    return "h264"


def _bgr(text: str) -> tuple[float, float, float]:
    parts = [float(v) for v in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"--ball: expected white, steel, red or B,G,R, got {text!r}")
    return parts[0], parts[1], parts[2]


def main(argv: Sequence[str] | None = None) -> int:
    """``tbexp {track,render} ...``; returns the exit status (0 ok, 1 some clips of a folder failed, 2 bad input)."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "track":
            return _track(args)
        _render(args)
    except (ValueError, OSError) as exc:
        if os.environ.get("TBEXP_DEBUG"):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0

