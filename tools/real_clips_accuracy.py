"""Track every clip of a folder that has a reference track and compare, in time, with it.

Each ``<clip>.truth.npz`` next to a clip (format: ``docs/video.md``, "Accuracy against
reference tracks") holds an independent track of the bob made by hand: the bob's centre
per decoded frame (``x, y``), the frames' timestamps (``t``), the angle about the pivot
where the pivot is known (``theta_deg``) and the period (``period_s``). A second pendulum in
the same clip has ``x2, y2, theta2_deg, period2_frames``.

The clip is tracked by ``track_video`` with no hints. The track is placed on the reference's
time axis by its first frame only (its own timestamps after that, so a wrong time base
shows), interpolated onto the reference's timestamps, and compared:

- ``corr θ``: the correlation of the angle with the reference's (``theta_deg``);
- ``corr x``: the correlation of the horizontal position (the only one where the pivot is unknown);
- ``period error``: the track's period against the reference's.

With two pendulums the track is compared with the one it matches (``pendulum``: ``1`` is
``x, y``; ``2`` is ``x2, y2``). A clip that cannot be tracked gets its error, and what its
frames are (decoded count and rate against the header).

Usage::

    python tools/real_clips_accuracy.py DIR [--csv out.csv]

It prints a markdown table and exits 0 if every clip met ``corr ≥ 0.998`` and ``|period
error| ≤ 1 %``, else 1.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import warnings
from dataclasses import dataclass, field

import numpy as np

from tbexp.cli.commands.video import VIDEO_SUFFIXES
from tbexp.sources.video import track_video
from tbexp.sources.video.io import inspect_stream

__all__ = ["Accuracy", "MIN_CORRELATION", "MAX_PERIOD_ERROR", "compare", "clips_with_reference", "accuracy_table", "main"]

#: What a clip must reach to pass (the acceptance of issue #25).
MIN_CORRELATION = 0.998
MAX_PERIOD_ERROR = 0.01


@dataclass
class Accuracy:
    """One clip's comparison with its reference (``nan`` where not measured)."""

    clip: str
    frames: int = -1
    frames_header: int = -1
    fps: float = math.nan
    fps_header: float = math.nan
    container: list[str] = field(default_factory=list)
    pendulum: int = 0
    corr_theta: float = math.nan
    corr_x: float = math.nan
    period: float = math.nan
    period_ref: float = math.nan
    error: str = ""

    @property
    def period_error(self) -> float:
        return self.period / self.period_ref - 1.0 if self.period_ref > 0 else math.nan

    @property
    def correlation(self) -> float:
        """The angle's correlation where the reference has the angle, else the horizontal position's."""
        return self.corr_theta if math.isfinite(self.corr_theta) else self.corr_x

    @property
    def passed(self) -> bool:
        return (not self.error and self.correlation >= MIN_CORRELATION
                and abs(self.period_error) <= MAX_PERIOD_ERROR)


def clips_with_reference(folder: str) -> list[tuple[str, str]]:
    """``(clip, reference)`` paths of the folder's clips that have a ``<clip>.truth.npz``."""
    out = []
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".truth.npz"):
            continue
        stem = name[: -len(".truth.npz")]
        for suffix in VIDEO_SUFFIXES + tuple(s.upper() for s in VIDEO_SUFFIXES):
            clip = os.path.join(folder, stem + suffix)
            if os.path.isfile(clip):
                out.append((clip, os.path.join(folder, name)))
                break
    return out


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 10 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return math.nan
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def _on(t_ref: np.ndarray, t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v(t)`` interpolated onto ``t_ref`` (``nan`` outside the track's span)."""
    ok = np.isfinite(v)
    return np.interp(t_ref, t[ok], v[ok], left=np.nan, right=np.nan)


def compare(rec, ref) -> tuple[int, float, float, float]:
    """``(pendulum, corr θ, corr x, reference period)`` of a tracked record against a reference (an ``npz``)."""
    m = rec.meta
    t_ref, f_ref = np.asarray(ref["t"], float), np.asarray(ref["frame"], float)
    t0 = float(np.interp(float(m["frames"][0]), f_ref, t_ref))
    t_frames = t0 + np.asarray(m["t_frames"], float)
    x_on = _on(t_ref, t_frames, np.asarray(m["x_px"], float))
    th_on = _on(t_ref, t0 + np.asarray(rec.t, float), np.degrees(np.asarray(rec.theta, float)))
    fps_ref = float(ref["fps"])
    best = None
    for k, (xk, thk, pk) in enumerate([("x", "theta_deg", "period_s"), ("x2", "theta2_deg", "period2_frames")], 1):
        if xk not in ref.files:
            continue
        cx = _corr(x_on, np.asarray(ref[xk], float))
        # the track's θ is measured from its rest point, the reference's from the vertical: correlation ignores the offset
        ct = _corr(th_on, np.asarray(ref[thk], float)) if thk in ref.files else math.nan
        period = float(ref[pk]) if pk in ref.files else math.nan
        if pk.endswith("_frames"):
            period /= fps_ref
        if best is None or abs(cx) > abs(best[2]):
            best = (k, ct, cx, period)
    assert best is not None, "the reference has no x"
    return best


def measure(clip: str, reference: str) -> Accuracy:
    """Track ``clip`` with no hints and compare it with ``reference`` (see the module docstring)."""
    acc = Accuracy(os.path.basename(clip))
    ref = np.load(reference, allow_pickle=False)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = track_video(clip, figures=False)
    except (ValueError, OSError) as exc:
        acc.error = " ".join(str(exc).split())
        try:
            st = inspect_stream(clip)
        except (ValueError, OSError):
            return acc
        acc.frames, acc.frames_header = st.frames - st.repeats, st.header_frames
        acc.fps, acc.fps_header, acc.container = st.content_fps, st.header_fps, list(st.findings)
        return acc
    q = rec.meta["quality"]
    acc.frames, acc.frames_header = q["frames_decoded"] - q["repeated_frames_dropped"], q["frames_header"]
    acc.fps, acc.fps_header, acc.container = q["fps_found"], q["fps_header"], list(q["container"])
    acc.pendulum, acc.corr_theta, acc.corr_x, acc.period_ref = compare(rec, ref)
    acc.period = float(rec.meta["period"])
    return acc


def _f(v: float, fmt: str) -> str:
    return format(v, fmt) if math.isfinite(v) else "–"


def accuracy_table(rows: list[Accuracy]) -> str:
    """The markdown table of :func:`measure`'s results."""
    lines = ["| clip | frames (header) | fps (header) | container | pendulum | corr θ | corr x | period s (ref) "
             "| period error | result |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for a in rows:
        result = "pass" if a.passed else ("error: " + a.error.replace("|", "/") if a.error else "below the bar")
        lines.append(
            f"| `{a.clip}` | {a.frames} ({a.frames_header}) | {_f(a.fps, '.4g')} ({_f(a.fps_header, '.4g')}) "
            f"| {'; '.join(a.container).replace('|', '/') or '–'} | {a.pendulum or '–'} | {_f(a.corr_theta, '.5f')} "
            f"| {_f(a.corr_x, '.5f')} | {_f(a.period, '.4f')} ({_f(a.period_ref, '.4f')}) "
            f"| {_f(100 * a.period_error, '+.2f') + ' %' if math.isfinite(a.period_error) else '–'} | {result} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", help="clips with their <clip>.truth.npz")
    ap.add_argument("--csv", default=None, help="also write the rows to this csv")
    args = ap.parse_args(argv)
    if not os.path.isdir(args.folder):
        print(f"error: not a folder: {args.folder}", file=sys.stderr)
        return 2
    pairs = clips_with_reference(args.folder)
    if not pairs:
        print(f"error: no clip with a <clip>.truth.npz in {args.folder}", file=sys.stderr)
        return 2
    rows = [measure(c, r) for c, r in pairs]
    print(accuracy_table(rows))
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["clip", "frames", "frames_header", "fps", "fps_header", "container", "pendulum", "corr_theta",
                        "corr_x", "period_s", "period_ref_s", "period_error", "passed", "error"])
            for a in rows:
                w.writerow([a.clip, a.frames, a.frames_header, a.fps, a.fps_header, " | ".join(a.container), a.pendulum,
                            a.corr_theta, a.corr_x, a.period, a.period_ref, a.period_error, a.passed, a.error])
    return 0 if all(a.passed for a in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
