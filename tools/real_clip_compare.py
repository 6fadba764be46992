"""One real clip against its reference track, in detail, with hints if given (the folder table is
``tools/real_clips_accuracy.py``): which pendulum was tracked, the pivot's method and place, the
angle in the scene's and in the frame's axes, the camera's motion.

::

    python tools/real_clip_compare.py [FOLDER] [--bob N] [--start X,Y] [clip ...]

For each clip with a ``<clip>.truth.npz``: the track (no hints unless given), interpolated onto
the reference's timestamps, and its correlation with the reference's horizontal position and
angle, and the period against the reference's. The reference's ``x, y`` (or ``x2, y2`` when
the tracked bob is the second pendulum: the one nearer to it) are the bob in px.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np


def compare(path: str, **options) -> dict:
    from tbexp.sources.video.track import track_auto

    ref = np.load(os.path.splitext(path)[0] + ".truth.npz", allow_pickle=True)
    trk = track_auto(path, **options)
    t = np.asarray(trk.times_ms, float) / 1000.0
    # the reference is in the frames' px: a track in the scene's (a moving camera) is compared in the frame's
    img = trk.x_image is not None
    x = np.asarray(trk.x_image if img else trk.x_px, float)
    y = np.asarray(trk.y_image if img else trk.y_px, float)
    ok = np.isfinite(x)
    t, x, y = t[ok], x[ok], y[ok]
    keys = [("x", "y", "theta_deg", "period_s")]
    if "x2" in ref.files:
        keys.append(("x2", "y2", "theta2_deg", "period2_frames"))
    best = None
    for kx, ky, kth, kp in keys:
        rx, ry = ref[kx], ref[ky]
        d = float(np.nanmedian(np.hypot(np.interp(ref["t"], t, x) - rx, np.interp(ref["t"], t, y) - ry)))
        if best is None or d < best[0]:
            best = (d, kx, ky, kth, kp)
    d, kx, ky, kth, kp = best
    rt = np.asarray(ref["t"], float)
    inside = (rt >= t[0]) & (rt <= t[-1]) & np.isfinite(ref[kx])
    xi = np.interp(rt[inside], t, x)
    yi = np.interp(rt[inside], t, y)
    corr_x = float(np.corrcoef(xi, ref[kx][inside])[0, 1])
    out = {"clip": os.path.basename(path), "bob": kx, "median_distance_px": d, "corr_x": corr_x,
           "frames": int(ok.sum()), "fps_track": float((len(t) - 1) / (t[-1] - t[0]))}
    th_ref = ref[kth][inside]
    if kx == "x" and "pivot_x_t" in ref.files:
        px, py = ref["pivot_x_t"][inside], ref["pivot_y_t"][inside]
    elif kx == "x2" and "pivot2_x_t" in ref.files:
        px, py = ref["pivot2_x_t"][inside], ref["pivot2_y_t"][inside]
    else:
        px, py = float(ref["pivot_x" if kx == "x" else "pivot2_x"]), float(ref["pivot_y" if kx == "x" else "pivot2_y"])
    good = np.isfinite(th_ref)
    if good.any():
        th = np.degrees(np.arctan2(xi - px, yi - py))
        out["corr_theta_ref_pivot"] = float(np.corrcoef(th[good], th_ref[good])[0, 1])
    # the period of the track: median interval between same-direction crossings of x - median(x)
    out["period_s"] = _period(t, x)
    p_ref = float(ref[kp]) if kp == "period_s" else float(ref[kp]) / float(ref["fps"])
    out["period_ref_s"] = p_ref
    out["period_error"] = out["period_s"] / p_ref - 1.0
    # tbexp's own angle (its pivot, its rest point), against the reference's
    try:
        from tbexp.sources.video.api import record_from_track

        rec = record_from_track(trk, figures=False)
        out["period_tbexp_s"] = float(rec.meta["period"])
        out["period_tbexp_error"] = out["period_tbexp_s"] / p_ref - 1.0
        out["pivot_method"] = rec.meta["quality"]["arc_method"].replace(" ", "_")
        out["pivot_tbexp"] = "{:.1f},{:.1f}".format(*rec.meta["pivot_px"])
        if rec.theta.size == trk.frames.size and good.any():
            tt = np.asarray(trk.times_ms, float) / 1000.0
            th = np.interp(rt[inside], tt, np.degrees(rec.theta))
            out["corr_theta_tbexp"] = abs(float(np.corrcoef(th[good], th_ref[good])[0, 1]))
            if rec.meta.get("theta_frame") is not None:  # the same angle in the frame (with the camera's roll)
                thf = np.interp(rt[inside], tt, np.degrees(rec.meta["theta_frame"]))
                out["corr_theta_tbexp_frame"] = abs(float(np.corrcoef(thf[good], th_ref[good])[0, 1]))
                out["camera_roll_deg"] = float(rec.meta["quality"]["camera_roll_deg"])
    except Exception as exc:  # noqa: BLE001 - reported, the track's numbers stand
        out["record_error"] = str(exc).replace(" ", "_")[:80]
    out["camera_shift_px"] = trk.camera_shift_px
    if img and good.any():  # the scene's track about the reference's pivot, where the camera put it first
        ok2 = np.isfinite(trk.x_px)
        tt = np.asarray(trk.times_ms, float)[ok2] / 1000
        xsi, ysi = np.interp(rt[inside], tt, trk.x_px[ok2]), np.interp(rt[inside], tt, trk.y_px[ok2])
        p0x, p0y = (float(np.nanmedian(px)), float(np.nanmedian(py))) if np.ndim(px) else (px, py)
        th = np.degrees(np.arctan2(xsi - p0x, ysi - p0y))
        out["corr_theta_scene"] = float(np.corrcoef(th[good], th_ref[good])[0, 1])
    return out


def _period(t: np.ndarray, x: np.ndarray) -> float:
    v = x - np.median(x)
    k = np.nonzero((v[:-1] < 0) & (v[1:] >= 0))[0]
    tc = t[k] - v[k] * (t[k + 1] - t[k]) / (v[k + 1] - v[k])
    return float(np.median(np.diff(tc))) if tc.size > 1 else math.nan


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", nargs="?", default="/work/shared/real-clips")
    ap.add_argument("clips", nargs="*")
    ap.add_argument("--bob", type=int, default=None)
    ap.add_argument("--start", default=None)
    a = ap.parse_args(argv)
    clips = a.clips or sorted(f for f in os.listdir(a.folder) if f.endswith((".mp4", ".mov", ".mkv", ".avi")))
    opts = {"frame_count_tolerance": 1000}
    if a.bob is not None:
        opts["bob"] = a.bob
    if a.start:
        opts["start_px"] = tuple(float(v) for v in a.start.split(","))
    for c in clips:
        try:
            r = compare(os.path.join(a.folder, c), **opts)
            print("  ".join(f"{k}={v:.5g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()))
        except Exception as exc:  # one line per clip that fails
            print(f"clip={c} error={exc}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
