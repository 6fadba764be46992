"""Every mover in the detection look, and which of them are pendulums.

When more than one object moves (a second pendulum, a hand, a person), :func:`find_movers`
finds them all: each reduced frame's difference from the median background is thresholded,
opened; the regions that move in many frames are the movers (the band each bob sweeps), and a
mover's path is the centre of its motion in each frame. A mover is
told to be a pendulum by what makes it one: periodic motion along a circular arc, i.e.

- its **swing**: the extent of its path along its main direction (px);
- its **arc**: the least-squares circle through its path (its centre the pivot, its radius
  the arm) and the rms distance of the path from it;
- its **turns**: the reversals of its motion along the main direction, and the period from
  the crossings of the path's middle.

A pendulum swings at least :data:`MIN_SWING_SIZES` bob sizes, turns at least once, and its
path keeps within :data:`MAX_ARC_RMS` of its swing from the circle. The default bob is the
pendulum of largest swing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ._blobs import DISC3

__all__ = ["Mover", "find_movers", "MIN_SWING_SIZES", "MAX_ARC_RMS"]

#: A pendulum's swing is at least this many times its blob's size...
MIN_SWING_SIZES = 0.3
#: ... and its path keeps within this fraction of the swing from its circle (rms).
MAX_ARC_RMS = 0.12
#: A mover seen in fewer than this fraction of the look's frames is a passing blob.
MIN_SEEN = 0.4
#: A pixel moving strongly (or next to one that does) in at least this fraction of the frames, and in two
#: frames or more, belongs to a mover's region.
MIN_REGION_FRACTION = 0.04
#: Two regions active together in at most this fraction of the frames either is active in are one mover.
MAX_TOGETHER = 0.15

#: Pixels that move by at least this fraction of the frame's strongest motion (its 99.9th percentile).
STRONG_FRACTION = 0.4

_DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


@dataclass(frozen=True)
class Mover:
    """One moving object of the detection look (full-resolution px).

    Attributes
    ----------
    positions:
        ``(frame, x, y)`` where it was seen.
    size:
        Its blob's diameter (px, from the 90th percentile of its areas).
    swing:
        Extent of its path along the path's main direction (px).
    pivot, arm, arc_rms:
        The circle through its path: centre, radius, rms distance of the path from it
        (``nan`` for fewer than 5 points).
    turns:
        Reversals of its motion along the main direction.
    period_frames:
        Twice the median interval between crossings of the path's middle (frames; ``nan``
        with fewer than two crossings).
    """

    positions: tuple[tuple[int, float, float], ...]
    size: float
    swing: float
    pivot: tuple[float, float]
    arm: float
    arc_rms: float
    turns: int
    period_frames: float

    @property
    def is_pendulum(self) -> bool:
        """Periodic motion along a circular arc: it swings, turns, and keeps to its circle."""
        return (self.swing >= MIN_SWING_SIZES * self.size and self.turns >= 1
                and math.isfinite(self.arc_rms) and self.arc_rms <= MAX_ARC_RMS * self.swing)

    @property
    def start(self) -> tuple[float, float]:
        """Where it was first seen (px): a ``start_px`` hint that selects it."""
        return self.positions[0][1], self.positions[0][2]

    def why(self) -> str:
        """Its numbers in words (for the candidates' list)."""
        kind = "pendulum" if self.is_pendulum else "not a pendulum"
        per = f", period {self.period_frames:.1f} frames" if math.isfinite(self.period_frames) else ""
        return (f"near ({self.start[0]:.0f}, {self.start[1]:.0f}) px, swing {self.swing:.0f} px, "
                f"pivot ({self.pivot[0]:.0f}, {self.pivot[1]:.0f}) px, arm {self.arm:.0f} px, arc rms "
                f"{self.arc_rms:.1f} px, {self.turns} turns{per} ({kind})")


def _strong_motion(diff: np.ndarray, thr: float) -> np.ndarray:
    """The strong part of a frame's motion (uint8 mask), opened (3 px).

    The bobs (their contrast), not the edges a camera's residual drift leaves, nor the thin
    rods and the mechanism around the pivots: at least ``thr`` and at least
    :data:`STRONG_FRACTION` of the frame's 99.9th percentile.
    """
    strong = max(thr, STRONG_FRACTION * float(np.percentile(diff, 99.9)))
    return cv2.morphologyEx((diff > strong).astype(np.uint8), cv2.MORPH_OPEN, DISC3)


def _describe(track, indices, factor: float) -> Mover:
    from ..calibration import fit_circle

    i = np.array([p[0] for p in track])
    x = np.array([p[1] for p in track]) * factor + 0.5 * (factor - 1)
    y = np.array([p[2] for p in track]) * factor + 0.5 * (factor - 1)
    area = np.array([p[3] for p in track]) * factor * factor
    size = 2.0 * math.sqrt(float(np.percentile(area, 90)) / math.pi)
    xy = np.stack([x, y], 1)
    c = xy - xy.mean(0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    u = c @ vt[0]
    swing = float(u.max() - u.min())
    pivot, arm, rms = (math.nan, math.nan), math.nan, math.nan
    if len(x) >= 5 and swing > 0:
        try:
            cx, cy, r = fit_circle(x, y)
            res = np.hypot(x - cx, y - cy) - r
            pivot, arm, rms = (float(cx), float(cy)), float(r), float(np.sqrt(np.mean(res**2)))
        except (ValueError, np.linalg.LinAlgError):
            pass
        # a path too straight for a circle: its rms from the line is its arc's
        line_rms = float(np.sqrt(np.mean((c @ vt[1]) ** 2)))
        if not math.isfinite(rms) or rms > line_rms:
            rms = line_rms
    # reversals of the motion along the main direction, beyond the noise (hysteresis)
    hyst = max(0.1 * swing, 1.0 * factor)
    turns, direction, ext = 0, 0, u[0]
    for v in u[1:]:
        if direction >= 0 and v < ext - hyst:
            turns += direction > 0
            direction, ext = -1, v
        elif direction <= 0 and v > ext + hyst:
            turns += direction < 0
            direction, ext = 1, v
        elif (direction > 0 and v > ext) or (direction < 0 and v < ext):
            ext = v
    frames = np.asarray(indices, float)[i]
    mid = 0.5 * (u.max() + u.min())
    s = u - mid
    k = np.nonzero(np.sign(s[:-1]) * np.sign(s[1:]) < 0)[0]
    tc = frames[k] - s[k] * (frames[k + 1] - frames[k]) / (s[k + 1] - s[k])
    period = 2.0 * float(np.median(np.diff(tc))) if tc.size >= 2 else math.nan
    positions = tuple((int(indices[a]), float(px), float(py)) for a, px, py in zip(i, x, y, strict=True))
    return Mover(positions=positions, size=size, swing=swing, pivot=pivot, arm=arm, arc_rms=rms, turns=turns,
                 period_frames=period)


def find_movers(frames, indices: list[int], factor: int, bg: np.ndarray, thr: float, min_size_px: float = 4.0
                ) -> list[Mover]:
    """Every mover of the look frames (reduced, normalised; ``bg`` their median background), pendulums first, largest swing first.

    Each mover is a region of the frame that moves strongly in at least
    :data:`MIN_REGION_FRACTION` of the frames (the band a bob sweeps; two pendulums side by
    side sweep two bands); its path is the difference-weighted centre of its strong motion
    in each frame. ``thr``: the moving pixels' threshold (gray levels of the reduced frames);
    ``factor``: full-resolution px per reduced px; ``min_size_px``: the smallest blob
    (diameter, reduced px).
    """
    min_area = 0.25 * math.pi * min_size_px**2
    n = len(frames)
    diffs = [np.abs(frames[i] - bg) for i in range(n)]
    masks = [_strong_motion(d, thr) for d in diffs]
    # a small fast bob covers each pixel of its band in few frames: each frame's motion is
    # widened by a pixel, and the band's dots joined (a closing of 5 px)
    count = np.sum([cv2.dilate(m, DISC3) for m in masks], axis=0)
    often = (count >= max(2.0, MIN_REGION_FRACTION * n)).astype(np.uint8)
    often = cv2.morphologyEx(often, cv2.MORPH_CLOSE, _DISC5)
    n_reg, lab, stats, _ = cv2.connectedComponentsWithStats(often, connectivity=8)
    grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(min_size_px) + 1, 2 * int(min_size_px) + 1))
    r = int(min_size_px)
    regions = []  # (box, region mask, per frame (x, y, area) or None)
    for j in range(1, n_reg):
        if stats[j, cv2.CC_STAT_AREA] < min_area:
            continue
        x0, y0, w, h = (int(v) for v in stats[j, :4])
        xa, ya, xb, yb = max(0, x0 - r), max(0, y0 - r), min(bg.shape[1], x0 + w + r), min(bg.shape[0], y0 + h + r)
        region = cv2.dilate((lab[ya:yb, xa:xb] == j).astype(np.uint8), grow).view(bool)
        seen = []
        for i in range(n):
            m = masks[i][ya:yb, xa:xb].view(bool) & region
            area = float(np.count_nonzero(m))
            mom = None
            if area >= min_area:
                # the centre of its strongest part (at least half its peak): the bob, not its thread or rod
                d = diffs[i][ya:yb, xa:xb] * m
                level = np.float32(0.5 * float(d.max()))
                mom = cv2.moments(np.where(d > level, d - level, np.float32(0)).astype(np.float32))
            seen.append((mom["m10"], mom["m01"], mom["m00"], area, xa, ya) if mom and mom["m00"] > 0 else None)
        regions.append(seen)
    # the parts of one band (a bob passing in front of a post splits it) are never active together:
    # regions active in turn (each in a fifth of the frames or more, together in at most MAX_TOGETHER
    # of the frames either is) are one mover
    groups = [[k] for k in range(len(regions))]
    active = [np.array([v is not None for v in seen]) for seen in regions]
    merged = True
    while merged:
        merged = False
        for a in range(len(groups)):
            for b in range(a + 1, len(groups)):
                act_a = np.any([active[k] for k in groups[a]], axis=0)
                act_b = np.any([active[k] for k in groups[b]], axis=0)
                either = np.count_nonzero(act_a | act_b)
                if (min(act_a.sum(), act_b.sum()) >= 0.2 * n and either >= MIN_SEEN * n
                        and np.count_nonzero(act_a & act_b) <= MAX_TOGETHER * either):
                    groups[a] += groups.pop(b)
                    merged = True
                    break
            if merged:
                break
    movers = []
    for g in groups:
        track = []
        for i in range(n):
            parts = [p for k in g if (p := regions[k][i]) is not None]
            if not parts:
                continue
            m00 = sum(p[2] for p in parts)
            x = sum(p[0] + p[4] * p[2] for p in parts) / m00
            y = sum(p[1] + p[5] * p[2] for p in parts) / m00
            track.append((i, x, y, sum(p[3] for p in parts)))
        if len(track) >= max(5, MIN_SEEN * n):
            movers.append(_describe(track, indices, factor))
    movers = [m for m in movers if m.swing > 0]
    movers.sort(key=lambda m: (not m.is_pendulum, -m.swing))
    return movers
