"""Show the user what was tracked: a PNG contact sheet and an overlay video.

- :func:`contact_sheet` — a few frames with the tracked point, the fitted circle and the
  pivot drawn on them (an arrow when the pivot is outside the frame), each candidate mover
  numbered where it was first seen (the bob in red) with a caption line saying why it was
  chosen, and θ(t) with the per-frame confidence below (gaps marked);
- :func:`write_overlay` — the clip again, every frame annotated the same way
  (``tbexp track clip.mp4 --overlay out.mp4``).
"""

from __future__ import annotations

import io
import math
import os
import textwrap

import cv2
import numpy as np

from ...record import Record
from ..errors import VideoError
from .io import open_video, probe_video, read_frames

__all__ = ["contact_sheet", "write_overlay"]


def _pivot_marks(ax, pivot, w, h, arm):
    px, py = pivot
    th = np.linspace(-math.pi, math.pi, 2000)
    cx, cy = px + arm * np.sin(th), py + arm * np.cos(th)
    keep = (cx > -w) & (cx < 2 * w) & (cy > -h) & (cy < 2 * h)
    ax.plot(cx[keep], cy[keep], "-", color="deepskyblue", lw=0.8)
    if 0 <= px < w and 0 <= py < h:
        ax.plot(px, py, "+", color="deepskyblue", ms=10, mew=2)
    else:  # an arrow from the frame's edge toward the pivot
        ex, ey = min(max(px, 0.04 * w), 0.96 * w), min(max(py, 0.04 * h), 0.96 * h)
        d = math.hypot(px - ex, py - ey) or 1.0
        ax.annotate(f"pivot ({px:.0f}, {py:.0f})", xy=(ex, ey), xytext=(ex - 0.12 * w * (px - ex) / d,
                    ey - 0.12 * h * (py - ey) / d), color="deepskyblue", fontsize=7,
                    arrowprops={"arrowstyle": "->", "color": "deepskyblue"})


def _candidate_marks(ax, q) -> None:
    """Each mover of the detection look, numbered where it was first seen; the tracked one in red."""
    for j, c in enumerate(q.get("candidates", [])):
        chosen = j + 1 == q.get("bob")
        colour = "red" if chosen else ("deepskyblue" if c["pendulum"] else "yellow")
        x, y = c["start_px"]
        ax.plot(x, y, "s", mfc="none", mec=colour, ms=11, mew=1.2)
        ax.annotate(str(j + 1), (x, y), xytext=(6, -6), textcoords="offset points", color=colour, fontsize=8,
                    fontweight="bold")


def _choice_caption(q) -> str:
    """One line: which mover is the bob and why (empty with a single mover)."""
    cands = q.get("candidates", [])
    if not cands:
        return ""
    others = ", ".join(f"{j + 1}: {c['swing_px']:.0f} px{'' if c['pendulum'] else ' (not a pendulum)'}"
                       for j, c in enumerate(cands) if j + 1 != q.get("bob"))
    why = q.get("bob_choice", "").split(" (--bob")[0].replace(", of ", " of ")
    return f"bob: {why}" + (f"; other swings {others}" if others else "")


def contact_sheet(trk, rec: Record, *, dpi: int = 100) -> bytes:
    """PNG bytes: the kept frames with the track drawn on them, and θ(t) with the confidence.

    Parameters
    ----------
    trk:
        The :class:`~tbexp.sources.video.track.AutoTrack`.
    rec:
        The record made from it (``meta``: pivot_px, arm_px, x_px, y_px, t_frames).
    """
    from matplotlib.figure import Figure

    m = rec.meta
    stills = sorted(trk.stills.items())
    ncol = max(1, len(stills))
    fig = Figure(figsize=(2.6 * ncol, 5.0), layout="constrained")
    gs = fig.add_gridspec(2, ncol, height_ratios=[1.3, 1.0])
    frames = trk.frames
    for j, (k, img) in enumerate(stills):
        ax = fig.add_subplot(gs[0, j])
        h, w = img.shape
        ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
        _pivot_marks(ax, m["pivot_px"], w, h, m["arm_px"])
        i = int(np.searchsorted(frames, k))
        i = min(i, frames.size - 1)
        ax.plot(m["x_px"], m["y_px"], "-", color="orange", lw=0.6, alpha=0.7)
        ax.plot(m["x_px"][i], m["y_px"][i], "o", mfc="none", mec="red", ms=8, mew=1.5)
        if j == 0:
            _candidate_marks(ax, m["quality"])
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_title(f"frame {k}  conf {trk.score[i]:.2f}", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    ax = fig.add_subplot(gs[1, :])
    ax.plot(rec.t, np.degrees(rec.theta), "-", color="k", lw=0.8, label="θ")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("θ (deg)")
    ax2 = ax.twinx()
    tf = m["t_frames"] - m["t_frames"][0]
    ax2.plot(tf, trk.score, "-", color="tab:green", lw=0.6, alpha=0.8)
    gaps = ~np.isfinite(trk.x_px)
    if gaps.any():
        ax2.plot(tf[gaps], trk.score[gaps], "x", color="red", ms=4, label="gap (interpolated)")
        ax2.legend(loc="lower right", fontsize=7)
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("confidence", color="tab:green")
    q = m["quality"]
    ax.set_title(f"{os.path.basename(m['path'])}: {m['n_frames']} frames, {m['rate']:.4g} Hz"
                 f"{' (VFR, resampled)' if q['variable_frame_rate'] else ''}; arm {m['arm_px']:.0f} px "
                 f"({q['arc_method']}), rest: {m['rest_method']}"
                 + ("\n" + "\n".join(textwrap.wrap(_choice_caption(q), 30 * ncol + 40)) if q.get("candidates") else "")
                 + (f"\ncamera followed: up to {q['camera_shift_px']:.1f} px" if q.get("camera_followed") else ""),
                 fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def write_overlay(rec: Record, out: str | os.PathLike, *, codec: str = "mp4v") -> str:
    """Write the clip with the track drawn on every frame (tracked point, circle, pivot, θ).

    Parameters
    ----------
    rec:
        A record from ``track_video(..., method="auto")`` (``meta``: path, x_px, y_px,
        pivot_px, arm_px, quality.first_frame).
    out:
        The overlay video (``mp4v`` in an ``.mp4`` by default).

    Returns
    -------
    str
        The path written.
    """
    m = rec.meta
    out = os.fspath(out)
    info = probe_video(m["path"])
    fps = info.fps if math.isfinite(info.fps) else m["rate"]
    writer = cv2.VideoWriter(out, cv2.VideoWriter.fourcc(*codec), fps, (info.width, info.height))
    if not writer.isOpened():
        raise VideoError(f"cannot open a {codec!r} video writer", path=out)
    px, py = m["pivot_px"]
    arm = m["arm_px"]
    th = np.linspace(-math.pi, math.pi, 4000)
    circ = np.column_stack([px + arm * np.sin(th), py + arm * np.cos(th)])
    inside = (circ[:, 0] > -10) & (circ[:, 0] < info.width + 10) & (circ[:, 1] > -10) & (circ[:, 1] < info.height + 10)
    circ = np.round(circ[inside] * 4).astype(np.int32)
    k0 = int(m["quality"]["first_frame"])
    theta_f = np.degrees(np.arctan2(m["x_px"] - px, m["y_px"] - py))
    conf = m["quality"]["confidence"]
    cands = m["quality"].get("candidates", [])
    caption = _choice_caption(m["quality"])
    numbers = np.asarray(m["frames"]) if "frames" in m else k0 + np.arange(m["x_px"].size)  # in the file
    cap = open_video(m["path"])
    try:
        for k, frame in read_frames(cap, info, 10**9):
            # a repeated frame (dropped from the track) shows the frame it repeats
            i = int(np.searchsorted(numbers, k, side="right")) - 1
            if i + 1 >= numbers.size and k != numbers[-1]:
                i = -1  # past the track's end
            if circ.size:
                cv2.polylines(frame, [circ], False, (255, 200, 0), 1, cv2.LINE_AA, shift=2)
            if 0 <= px < info.width and 0 <= py < info.height:
                cv2.drawMarker(frame, (int(px), int(py)), (255, 200, 0), cv2.MARKER_CROSS, 16, 2)
            if 0 <= i < m["x_px"].size:
                c = (int(round(m["x_px"][i] * 4)), int(round(m["y_px"][i] * 4)))
                cv2.circle(frame, c, int(round(2 * m["bob_diameter_px"])), (0, 0, 255), 1, cv2.LINE_AA, shift=2)
                cv2.drawMarker(frame, (c[0] // 4, c[1] // 4), (0, 0, 255), cv2.MARKER_CROSS, 8, 1)
                cv2.line(frame, (int(px * 4), int(py * 4)), c, (0, 200, 255), 1, cv2.LINE_AA, shift=2)
                cv2.putText(frame, f"frame {k}  angle from vertical {theta_f[i]:+.2f} deg  confidence {conf[i]:.2f}", (8, 20),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 255), 1, cv2.LINE_AA)
            for j, c in enumerate(cands):  # each mover where it was first seen, numbered; the bob in red
                colour = (0, 0, 255) if j + 1 == m["quality"].get("bob") else (255, 200, 0)
                cx, cy = int(round(c["start_px"][0])), int(round(c["start_px"][1]))
                cv2.rectangle(frame, (cx - 9, cy - 9), (cx + 9, cy + 9), colour, 1)
                cv2.putText(frame, str(j + 1), (cx + 11, cy + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
            if caption:
                cv2.putText(frame, caption[:110], (8, info.height - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 255), 1,
                            cv2.LINE_AA)
            writer.write(frame)
    finally:
        cap.release()
        writer.release()
    return out
