"""Check ``method=auto`` on a real recording against an independent colour segmentation.

A real clip has no ground truth. For a bob of a saturated colour (a red or blue ball, a
Christmas bauble) on a pale background, a plain HSV threshold finds it independently of
tbexp's tracker (no background model, no template, no silhouette refinement): the
centroid of the largest saturated blob in each frame. This script tracks the clip with
``tbexp.sources.video.track_auto`` and compares, frame by frame:

- the two positions (px);
- the two angles about one common pivot (the circle fitted to the reference path), which
  removes the fit's own uncertainty from the comparison;
- the pivot and arm that tbexp's ``fit_arc`` finds on each path;
- the period and the length it implies for a simple pendulum, ``g T² / 4π²``, to compare
  with a measured string length.

Usage::

    python tools/check_real_video.py clip.mp4 [--min-saturation 120] [--hue LO,HI]

``--hue`` keeps a hue band (OpenCV's 0–180 scale; a band with LO > HI wraps, e.g.
``170,10`` for red). It prints a short report and exits 0; it fails with a one-line error if
the clip has no saturated blob in some frame (then this check does not apply to it).
"""

from __future__ import annotations

import argparse
import math
import sys

import cv2
import numpy as np

from tbexp.sources.video.geometry import G, angles_about, fit_arc, oscillation_period
from tbexp.sources.video.track import track_auto


def colour_centroids(path: str, min_saturation: int, hue: tuple[int, int] | None) -> np.ndarray:
    """Centroid (x, y) of the largest saturated blob of every frame, in display coordinates."""
    cap = cv2.VideoCapture(path)
    out = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
        mask = (hsv[..., 1] >= min_saturation) & (hsv[..., 2] >= 40)
        if hue is not None:
            lo, hi = hue
            h = hsv[..., 0]
            mask &= ((h >= lo) & (h <= hi)) if lo <= hi else ((h >= lo) | (h <= hi))
        n, _, stats, cen = cv2.connectedComponentsWithStats(mask.astype(np.uint8))
        if n < 2:
            raise SystemExit(f"{path}: frame {len(out)}: no saturated blob; this check needs a coloured bob")
        out.append(cen[1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))])
    return np.asarray(out, float)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("clip")
    ap.add_argument("--min-saturation", type=int, default=120)
    ap.add_argument("--hue", default=None, help="LO,HI hue band (0-180, wraps if LO > HI)")
    a = ap.parse_args(argv)
    hue = tuple(int(v) for v in a.hue.split(",")) if a.hue else None

    trk = track_auto(a.clip)
    frames = np.asarray(trk.frames)
    x, y = np.asarray(trk.x_px, float), np.asarray(trk.y_px, float)
    ref = colour_centroids(a.clip, a.min_saturation, hue)[frames]
    ok = np.isfinite(x) & np.isfinite(y)
    d = np.hypot(x - ref[:, 0], y - ref[:, 1])[ok]

    fit_t, fit_r = fit_arc(x[ok], y[ok]), fit_arc(ref[ok, 0], ref[ok, 1])
    th_t = np.degrees(angles_about(x[ok], y[ok], fit_r.pivot))
    th_r = np.degrees(angles_about(ref[ok, 0], ref[ok, 1], fit_r.pivot))
    dth = th_t - th_r
    t = np.asarray(trk.times_ms, float)[ok] / 1e3
    period, _ = oscillation_period(t - t[0], np.radians(th_t - np.mean(th_t)))

    print(f"{a.clip}: {ok.sum()} of {frames.size} frames tracked")
    print(f"  position, tbexp vs colour centroid: median {np.median(d):.2f} px, rms {np.sqrt(np.mean(d**2)):.2f} px, "
          f"max {d.max():.2f} px (offset {np.mean(x[ok] - ref[ok, 0]):+.2f}, {np.mean(y[ok] - ref[ok, 1]):+.2f} px)")
    print(f"  angle about the reference pivot: rms {np.sqrt(np.mean((dth - dth.mean()) ** 2)):.3f} deg, "
          f"max {np.abs(dth - dth.mean()).max():.3f} deg (constant offset {dth.mean():+.3f} deg)")
    for name, f in (("tbexp path", fit_t), ("colour path", fit_r)):
        print(f"  {name:11s}: pivot ({f.pivot[0]:.1f}, {f.pivot[1]:.1f}) px, arm {f.radius:.1f} ± {f.radius_sigma:.1f} px, "
              f"sagitta {f.sagitta:.1f} px, rms residual {f.rms_residual:.2f} px")
    print(f"  period {period:.4f} s -> simple-pendulum length g T^2 / 4 pi^2 = {G * period**2 / (4 * math.pi**2):.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
