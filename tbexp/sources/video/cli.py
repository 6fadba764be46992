"""Command line: ``tbexp track`` (a video → the angle time series) and ``tbexp render``.

::

    tbexp track clip.mp4 [--method auto|paper] [--length 1.168] [--overlay out.mp4]
                         [--sheet sheet.png] [--out clip.csv]
    tbexp render clip.mp4 --case case2 --theta0 11.2 --duration 20 [--fps 240 ...]
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

import numpy as np
from ...model.apparatus import BALL_DIAMETER, LENGTH

__all__ = ["main"]


def _pair(text: str) -> tuple[float, float]:
    parts = text.replace("x", ",").split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers 'X,Y', got {text!r}")
    return float(parts[0]), float(parts[1])


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tbexp", description="track or render pendulum videos")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("track", help="track a video and print / write the angle time series")
    p.add_argument("path", help="the video file")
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
    r.add_argument("--codec", default="mp4v", help="mp4v, MJPG (OpenCV) or h264, hevc (PyAV)")
    r.add_argument("--ball", default="white", help="white (with the black point), steel, red, or B,G,R")
    r.add_argument("--background", default="texture", help="texture, clutter, wall, gradient or a gray level")
    r.add_argument("--flicker", type=_pair, default=None, metavar="AMP,HZ", help="lighting flicker (fraction, Hz)")
    r.add_argument("--rotation", type=int, default=0, choices=(0, 90, 180, 270), help="rotation metadata (deg)")
    r.add_argument("--seed", type=int, default=0)
    return parser


def _track(args) -> None:
    from .api import track_video

    opts = dict(method=args.method, fps=args.fps, confirm_fps=args.confirm_fps, scale_px_per_m=args.scale,
                rest_px=args.rest, pivot_px=args.pivot, start_px=args.start, cutoff=args.cutoff, mirror=args.mirror)
    if args.method == "paper":
        opts.update(window=args.window, sigma=args.sigma, length=args.length or LENGTH,
                    ball_diameter=args.ball_diameter or BALL_DIAMETER, rest=args.rest_mode if args.rest_mode != "symmetry" else "auto")
    else:
        opts.update(length=args.length, ball_diameter=args.ball_diameter,
                    rest=args.rest_mode if args.rest_mode != "arc" else "auto", figures=bool(args.sheet))
    rec = track_video(args.path, **opts)
    mt = rec.meta
    print(f"{mt['path']}: {mt['n_frames']} frames at {mt['rate']:g} Hz ({mt['method']})")
    scale = mt["scale_px_per_m"]
    print(f"  scale {scale:.2f} px/m ({mt['scale_method']}), " if scale else "  scale unknown, ", end="")
    print(f"rest point ({mt['rest_px'][0]:.2f}, {mt['rest_px'][1]:.2f}) px ({mt['rest_method']})")
    print(f"  theta from {np.degrees(rec.theta.min()):.3f} to {np.degrees(rec.theta.max()):.3f} deg")
    if mt["method"] == "auto":
        q = mt["quality"]
        print(f"  pivot ({mt['pivot_px'][0]:.1f}, {mt['pivot_px'][1]:.1f}) px, arm {mt['arm_px']:.1f} px "
              f"({q['arc_method']}, rms {q['arc_rms_px']:.3f} px), period {mt['period']:.4f} s")
        print(f"  confidence min {q['min_confidence']:.2f} median {q['median_confidence']:.2f}, "
              f"{q['interpolated_frames']} frames interpolated, {q['redetected_frames']} re-detected, "
              f"variable frame rate: {'yes (resampled)' if q['variable_frame_rate'] else 'no'}")
        if q.get("full_rotations"):
            frames = ", ".join(str(k) for k in q["full_rotation_frames"][:8]) + (" …" if q["full_rotations"] > 8 else "")
            print(f"  {q['full_rotations']} full rotation(s): over the top at frame(s) {frames}; theta is unwrapped "
                  f"(past ±180 deg), period from the {q['period_kind']}")
        if args.sheet:
            with open(args.sheet, "wb") as fh:
                fh.write(mt["figures"]["video_track.png"])
            print(f"  wrote {args.sheet}")
        if args.overlay:
            from .overlay import write_overlay

            print(f"  wrote {write_overlay(rec, args.overlay)}")
    else:
        print(f"  min contrast {mt['tracking_min_contrast']:.1f}")
    if args.out:
        from ..csvfile import write_csv_record

        write_csv_record(rec, args.out)
        print(f"  wrote {args.out}")


def _render(args) -> None:
    from ...model.simulate import simulate
    from ..render import BALLS, DEFAULT_SCALE_PX_PER_M, jittered_times, render_video

    rec = simulate(args.case, args.theta0, duration=args.duration, rate=max(args.fps, 240.0))
    ball = dict(BALLS[args.ball]) if args.ball in BALLS else dict(BALLS["white"], ball_color=_bgr(args.ball),
                                                                    point_diameter=0.0)
    times = jittered_times(args.duration, args.fps, args.jitter, seed=args.seed) if args.jitter else None
    bg = float(args.background) if args.background.replace(".", "", 1).isdigit() else args.background
    out = render_video(
        rec, args.path, scale_px_per_m=args.scale or DEFAULT_SCALE_PX_PER_M,
        resolution=(int(args.resolution[0]), int(args.resolution[1])), fps=args.fps, frame_times=times,
        noise=args.noise, codec=args.codec, background=bg, flicker=args.flicker, rotation=args.rotation,
        seed=args.seed, **ball,
    )
    print(f"wrote {out.path}: {out.n_frames} frames {out.resolution[0]}x{out.resolution[1]} at {out.fps:g} Hz, "
          f"scale {out.scale_px_per_m:g} px/m, rest point ({out.rest_px[0]:.2f}, {out.rest_px[1]:.2f}) px")


def _bgr(text: str) -> tuple[float, float, float]:
    parts = [float(v) for v in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"--ball: expected white, steel, red or B,G,R, got {text!r}")
    return parts[0], parts[1], parts[2]


def main(argv: Sequence[str] | None = None) -> int:
    """``tbexp {track,render} ...``; returns the exit status (0 ok, 2 bad input)."""
    args = _parser().parse_args(argv)
    try:
        _track(args) if args.command == "track" else _render(args)
    except (ValueError, OSError) as exc:
        if os.environ.get("TBEXP_DEBUG"):
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
