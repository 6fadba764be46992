"""The pivot from the rod: where the rod's lines, frame after frame, cross.

A small swing makes a flat arc (a sagitta of a pixel or two), too flat for a circle fit to
find the pivot. A rod pendulum shows its pivot another way: the rod is a thin dark line from
the bob upwards, and every frame's rod line passes through the pivot. Per frame, the rod's
centre is found row by row above the bob (a black-hat filter: dark structures narrower than
its kernel, so a wide dark column or an edge next to the rod gives nothing), and a line
``x = a + b·(y − y_ref)`` is fitted to those centres (in the scene's px when the camera moves:
:attr:`~.track.AutoTrack.camera`). A fixed pivot ``(x_p, y_p)`` on every line means
``a_k = x_p − b_k·(y_p − y_ref)``: a straight-line fit of the intercepts against the slopes
gives the pivot (least squares, with outlying frames rejected). The spread of the slopes
(the swing itself) fixes the height of the pivot; too small a swing, too few rod lines, or
lines that do not meet in one point give no pivot (``None``).

Only used when the arc is too flat to fit, or short (sagitta < 5 px: a second cue, better
than the circle there; :func:`~.api.record_from_track`): the lab clips' long arcs are fitted
as before, and this costs them nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .camera import invert_points
from .io import open_video, to_gray

__all__ = ["RodPivot", "rod_pivot", "pivot_in_frames"]

#: At most this many frames, spread over the clip, are searched for the rod.
ROD_FRAMES = 120
#: A frame's rod line needs at least this fraction of its rows to show the rod.
MIN_ROW_FRACTION = 0.5
#: The rod lines must be found in at least this fraction of the searched frames.
MIN_FRAME_FRACTION = 0.5
#: The swing must turn the rod by at least this much (rad, peak to peak of the slopes) for the
#: lines' crossing to fix the pivot's height.
MIN_SLOPE_SPREAD = math.radians(1.5)


@dataclass(frozen=True)
class RodPivot:
    """The pivot where the rod's lines cross.

    Attributes
    ----------
    pivot:
        ``(x, y)`` px (the scene's when the camera moves, as the track's ``x_px, y_px``).
    sigma:
        Standard errors of ``(x, y)`` (px) from the lines' scatter about the crossing.
    frames:
        Number of frames whose rod line was used.
    searched:
        Frames searched.
    rms_px:
        RMS distance of the used lines from the pivot (px).
    slope_spread:
        Peak-to-peak of the rod's angle over the used frames (rad).
    track_index, shift_x:
        The used frames (indices into the track) and each line's horizontal miss of the pivot
        at its height (px).
    """

    pivot: tuple[float, float]
    sigma: tuple[float, float]
    frames: int
    searched: int
    rms_px: float
    slope_spread: float
    track_index: np.ndarray | None = None
    shift_x: np.ndarray | None = None


def pivot_in_frames(pivot: tuple[float, float], camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The scene's pivot carried into each frame by the camera path (``camera``: (n, 2, 3), scene to frame)."""
    a = np.asarray(camera, float)
    return (a[:, 0, 0] * pivot[0] + a[:, 0, 1] * pivot[1] + a[:, 0, 2],
            a[:, 1, 0] * pivot[0] + a[:, 1, 1] * pivot[1] + a[:, 1, 2])


def _rod_line(gray: np.ndarray, bx: float, by: float, size: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The rod's centre, row by row, above a bob at ``(bx, by)`` of diameter ``size`` (frame px); ``None`` if no rod shows."""
    h, w = gray.shape
    top = int(max(2, by - 0.6 * size - 5.0 * size))
    bottom = int(min(h - 3, by - 0.6 * size))
    if bottom - top < 10:
        return None
    half = int(math.ceil(4 + math.tan(math.radians(25)) * (bottom - top)))
    x0, x1 = int(max(0, bx - half)), int(min(w, bx + half + 1))
    if x1 - x0 < 9:
        return None
    roi = gray[top : bottom + 1, x0:x1].astype(np.float32)
    k = max(5, int(round(size / 6)) | 1)  # a rod a few px wide; the bob's width is several times more
    bh = cv2.morphologyEx(roi, cv2.MORPH_BLACKHAT, cv2.getStructuringElement(cv2.MORPH_RECT, (k, 1)))
    ys = np.arange(top, bottom + 1, dtype=float)
    # the first estimate: the strongest thin dark line through (near) the bob, over angles within ±25°
    best = None
    for ang in np.radians(np.arange(-25, 25.01, 0.5)):
        xs = bx - x0 + np.tan(ang) * (ys - by)  # the line through the bob's centre (the rod's axis, near it)
        xi = np.rint(xs).astype(int)
        ok = (xi >= 0) & (xi < x1 - x0)
        if ok.sum() < 0.8 * ys.size:
            continue
        s = float(np.mean(bh[np.nonzero(ok)[0], xi[ok]]))
        if best is None or s > best[0]:
            best = (s, ang)
    if best is None or best[0] <= 0:
        return None
    _, ang = best
    xs = bx - x0 + np.tan(ang) * (ys - by)
    # refined row by row: the black-hat's peak (a parabola through its top three px) within ±k px of the first line
    cx: list[float] = []
    cy: list[float] = []
    wt: list[float] = []
    for j in range(ys.size):
        c = int(round(xs[j]))
        lo, hi = max(0, c - k), min(x1 - x0, c + k + 1)
        v = bh[j, lo:hi]
        if v.size < 3:
            continue
        m = int(np.argmax(v))
        peak = float(v[m])
        if m == 0 or m == v.size - 1 or peak <= 0:
            continue
        a, b0, c2 = float(v[m - 1]), peak, float(v[m + 1])
        den = a - 2 * b0 + c2
        off = 0.5 * (a - c2) / den if den < 0 else 0.0
        cx.append(lo + m + off + x0)
        cy.append(float(ys[j]))
        wt.append(peak)
    if len(cx) < MIN_ROW_FRACTION * ys.size:
        return None
    px, py, pk = np.asarray(cx), np.asarray(cy), np.asarray(wt)
    strong = pk >= 0.35 * float(np.median(pk))  # rows where the rod is hidden (a strut, a shadow) drop out
    if strong.sum() < MIN_ROW_FRACTION * ys.size:
        return None
    return px[strong], py[strong]


def _fit_line(x: np.ndarray, y: np.ndarray, y_ref: float) -> tuple[float, float, float] | None:
    """``x = a + b (y − y_ref)``, fitted twice (rows off by more than 3 robust σ dropped): ``(a, b, rms)``."""
    keep = np.ones(x.size, bool)
    for _ in range(2):
        if keep.sum() < 10:
            return None
        b, a = np.polyfit(y[keep] - y_ref, x[keep], 1)
        res = x - (a + b * (y - y_ref))
        s = 1.4826 * float(np.median(np.abs(res[keep]))) + 0.05
        keep = np.abs(res) < 3 * s
    res = x[keep] - (a + b * (y[keep] - y_ref))
    return float(a), float(b), float(np.sqrt(np.mean(res**2)))


def rod_pivot(trk) -> RodPivot | None:
    """The pivot of a rod pendulum from its rod's lines in the clip's frames (see the module); ``None`` if no rod shows.

    ``trk``: an :class:`~.track.AutoTrack` (its path, frames, bob positions, size and camera).
    """
    frames = np.asarray(trk.frames)
    xi = np.asarray(trk.x_image if trk.x_image is not None else trk.x_px, float)
    yi = np.asarray(trk.y_image if trk.y_image is not None else trk.y_px, float)
    ok = np.isfinite(xi) & np.isfinite(yi)
    idx = np.nonzero(ok)[0]
    if idx.size < 10:
        return None
    pick = idx[np.unique(np.linspace(0, idx.size - 1, min(ROD_FRAMES, idx.size)).round().astype(int))]
    stream = getattr(trk, "stream", None)  # repeated frames dropped: the track's frame k is the file's raw_index[k]
    raw = np.asarray(stream.raw_index) if stream is not None and len(stream.raw_index) > int(frames[-1]) else None
    want = {int(frames[i] if raw is None else raw[int(frames[i])]): i for i in pick}
    size = float(trk.detection.size)
    cam = trk.camera
    y_ref = float(np.nanmedian(trk.y_px)) - 2.0 * size
    lines = []
    cap = open_video(trk.info.path, luma=True)
    try:
        n, last = 0, max(want)
        while n <= last:
            if n not in want:
                if not cap.grab():
                    break
                n += 1
                continue
            okr, frame = cap.read()
            if not okr or frame is None:
                break
            i = want[n]
            n += 1
            gray = frame if frame.ndim == 2 else to_gray(frame)
            rod = _rod_line(gray, float(xi[i]), float(yi[i]), size)
            if rod is None:
                continue
            rx, ry = rod
            if cam is not None:
                a = cam[i]
                if not np.all(np.isfinite(a)):
                    continue
                rx, ry = invert_points(a, rx, ry)
            fit = _fit_line(np.asarray(rx, float), np.asarray(ry, float), y_ref)
            if fit is not None and fit[2] < 1.5:
                lines.append((fit[0], fit[1], i))
    finally:
        cap.release()
    searched = len(want)
    if len(lines) < max(8, MIN_FRAME_FRACTION * searched):
        return None
    a, b, where = np.array(lines).T
    spread = float(np.ptp(np.arctan(b)))
    if spread < MIN_SLOPE_SPREAD:
        return None
    keep = np.ones(a.size, bool)
    for _ in range(3):  # a_k = x_p − b_k·(y_p − y_ref): the intercepts against the slopes, outliers out
        if keep.sum() < 8:
            return None
        slope, icpt = np.polyfit(b[keep], a[keep], 1)
        res = a - (icpt + slope * b)
        s = 1.4826 * float(np.median(np.abs(res[keep]))) + 0.02
        keep = np.abs(res) < 3 * s
    A = np.column_stack([np.ones(keep.sum()), b[keep]])
    slope, icpt = np.polyfit(b[keep], a[keep], 1)
    res = a[keep] - (icpt + slope * b[keep])
    dof = max(int(keep.sum()) - 2, 1)
    cov = np.linalg.inv(A.T @ A) * float(res @ res) / dof
    px, py = float(icpt), float(y_ref - slope)
    # the distance of a line from the pivot is its intercept residual times cos(angle)
    rms = float(np.sqrt(np.mean((res / np.sqrt(1 + b[keep] ** 2)) ** 2)))
    if not py < float(np.nanmin(trk.y_px)):
        return None
    shift = a - (icpt + slope * b)
    return RodPivot((px, py), (float(math.sqrt(cov[0, 0])), float(math.sqrt(cov[1, 1]))), int(keep.sum()), searched,
                    rms, spread, where[keep].astype(int), shift[keep])
