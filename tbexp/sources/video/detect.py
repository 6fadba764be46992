"""Find the bob with no hints: the one object that moves (``method="auto"``).

From the clip's first 0.6 s (:data:`DETECT_SECONDS`; 2.5 s if nothing moved in them),
decoded as luma, sampled (at most :data:`DETECT_FRAMES` frames) and reduced so that the
longer side is at most :data:`DETECT_SIZE` px:

1. each frame is divided by its median brightness (lighting flicker normalised);
2. the static background is the per-pixel median over the frames (the swinging bob is
   away from any pixel most of the time, so it vanishes from the median);
3. each frame's difference from the background is thresholded at 6 noise σ (the noise
   from the median absolute difference), cleaned by a morphological opening (a string,
   single pixels) and grouped into blobs (a dilation merges the pieces of one bob: its
   highlight and its dark rim);
4. the bob is the blob of largest motion energy (Σ|difference|); its first frame, centre
   and size start the tracker.

Whatever its colour or material (dark, white, coloured, shiny steel) and whatever the
static background (plain, textured, cluttered, a barrier and magnets in view), the bob is
what moves. Bad clips get a :class:`~tbexp.sources.errors.TrackLostError` naming the file
and a frame: nothing moves; two objects move; the whole picture moves (a moving camera).

The per-pixel work is done in fused passes (:mod:`._motion`, numba): each frame is reduced
and normalised as it is decoded (:class:`~.look.LookFrames`: block sums and a factor per
frame); one pass takes the median background (the part of a sorting network over rows that
places the middle) and the noise sample, and, for the threshold most clips have (6 levels,
known from a count of the sample), each frame's moving pixels' count and bounding box
without storing the differences (else a second pass does); the opening, the blobs and their
differences are computed on that box only, the bob's core closed and filled in one compiled
pass (:mod:`._morphology`).
They do the float32 arithmetic of the numpy expressions they replace, in the same order,
so the detection is the same (``tests/test_video_detect_kernels.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import TrackLostError
from ._kernels import (
    abs_difference,
    closed_filled,
    count_at_most,
    median_background,
    median_network,
    motion_boxes,
    opened_motion,
    sample_median,
)
from .camera import camera_motion
from .locate import fill_holes
from .look import LookFrames, normalise_brightness

__all__ = ["DETECT_SECONDS", "DETECT_SECONDS_LONG", "DETECT_FRAMES", "DETECT_SIZE", "Detection", "LookFrames", "detect_bob",
           "normalise_brightness"]

#: Seconds of the clip's start that the background model is built from (a first look).
DETECT_SECONDS = 0.6
#: The second, longer look when nothing was seen moving in the first.
DETECT_SECONDS_LONG = 2.5
#: At most this many frames of them are analysed (evenly spaced, plus the first four).
DETECT_FRAMES = 24
#: Longer side (px) of the reduced frames the detection works on.
DETECT_SIZE = 480
#: The background may drift this far (px, full resolution) during the detection's look
#: before the camera counts as moving (a phone on a table, auto-exposure), or this
#: fraction of the frame's width if that is more.
CAMERA_SHIFT_PX = 4.0
CAMERA_SHIFT_FRACTION = 0.005
#: At most this many of them make the median background.
BACKGROUND_FRAMES = 16

_DISC3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
_DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


def _noise_threshold(noise_sample: np.ndarray) -> float:
    """``max(6 · 1.4826 · median(noise_sample), 6)``: 6 noise σ (from the median absolute difference), at least 6 levels.

    When more than half the sample is at most :data:`_NOISE_AT_MOST_6` the median is too, and
    the threshold is 6 whatever it is: a count, not a selection (most clips' noise is below it).
    """
    if count_at_most(noise_sample, _NOISE_AT_MOST_6) >= noise_sample.size // 2 + 1:
        return 6.0
    return max(6.0 * (1.4826 * float(sample_median(noise_sample))), 6.0)


def _largest_median_at_6() -> np.float32:
    """The largest float32 ``m`` with ``6.0 * (1.4826 * float(m)) <= 6.0``."""
    m = np.float32(1.0 / 1.4826)
    while 6.0 * (1.4826 * float(m)) > 6.0:
        m = np.nextafter(m, np.float32(0))
    while 6.0 * (1.4826 * float(np.nextafter(m, np.float32(1)))) <= 6.0:
        m = np.nextafter(m, np.float32(1))
    return m


_NOISE_AT_MOST_6 = _largest_median_at_6()


def _percentile(vals: np.ndarray, q: float) -> float:
    """``np.percentile(vals, q)`` (its linear method, the same float arithmetic) by one partition, without its overhead.

    ``vals``: float32, one dimension, no NaN.
    """
    n = vals.size
    qq = q / 100
    vi = n * qq + (1 + qq * (1 - 1 - 1)) - 1  # numpy's virtual index for alpha = beta = 1
    if vi >= n - 1:
        return float(vals.max())
    lo = 0 if vi < 0 else int(np.floor(vi))
    part = np.partition(vals, (lo, lo + 1))
    a, b = part[lo], part[lo + 1]
    t = vi - lo
    d = b - a
    return float(b - d * (1 - t) if t >= 0.5 else a + d * t)


@dataclass(frozen=True)
class Detection:
    """The moving bob as found by the background model.

    Attributes
    ----------
    frame:
        First frame in which the bob is seen moving (the track starts there).
    x, y:
        Its centre in that frame (full-resolution px).
    size:
        Its diameter (full-resolution px; from the blob's area at its largest).
    positions:
        ``(frame, x, y)`` of the bob in each detection frame where it was found.
    background:
        The median background (reduced frame, brightness-normalised).
    factor:
        Reduction factor of the detection frames.
    changed_fraction:
        Median fraction of the frame that differs from the background (a moving camera
        makes it large).
    """

    frame: int
    x: float
    y: float
    size: float
    positions: tuple[tuple[int, float, float], ...]
    background: np.ndarray
    factor: int
    changed_fraction: float
    candidates: tuple = ()
    chosen: int = 0
    choice: str = ""
    camera_shift_px: float = 0.0
    camera_measured: bool = False


class CameraMoves(TrackLostError):
    """The background moves in the first look: the look is repeated, longer, registered on the background (:func:`~.camera.scene_motion`)."""


class SeveralMovers(TrackLostError):
    """More than one object moves in the first look: the look is repeated, longer, to tell the movers apart (:mod:`._movers`)."""


def _candidates_text(movers) -> str:
    return "; ".join(f"{k + 1}: {m.why()}" for k, m in enumerate(movers))


def _start_circle(diff: np.ndarray, thr: float, x: float, y: float, r: float) -> tuple[float, float, float] | None:
    """The circle of the moving blob at ``(x, y)`` (reduced px, radius about ``r``): its outline's fit (:func:`_blob_circle`), or ``None``."""
    h, w = diff.shape
    reach = int(math.ceil(2 * r + 6))
    x0, y0 = max(0, int(x) - reach), max(0, int(y) - reach)
    x1, y1 = min(w, int(x) + reach + 1), min(h, int(y) + reach + 1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    m = cv2.morphologyEx((diff[y0:y1, x0:x1] > thr).astype(np.uint8), cv2.MORPH_OPEN, _DISC3)
    n, lab = cv2.connectedComponents(m, connectivity=8)
    if n < 2:
        return None
    j = lab[min(y1 - y0 - 1, max(0, int(round(y)) - y0)), min(x1 - x0 - 1, max(0, int(round(x)) - x0))]
    if j == 0:
        return None
    blob = fill_holes(cv2.morphologyEx((lab == j).astype(np.uint8), cv2.MORPH_CLOSE, _DISC5)) > 0
    return _blob_circle(blob.astype(np.uint8), (x0, y0))


def _among_movers(look, indices, factor, bg, thr, changed_med, path, start_px, bob, min_size_px, value_range,
                  camera: bool = False):
    """The bob among all the movers of the look (:func:`~._movers.find_movers`): the one named, the one nearest the hint, else the pendulum of largest swing.

    The look's frames are first registered on the first one's background
    (:func:`~.camera.scene_motion`: a drifting or hand-held camera), the median background
    taken again from them.
    """
    from ._movers import find_movers
    from .camera import MIN_STABLE_FEATURES, scene_motion

    frames = look.frames if isinstance(look, LookFrames) else np.asarray(look, np.float32)
    lo, hi = value_range if value_range is not None else (float(frames.min()), float(frames.max()))
    scale = 255.0 / (hi - lo) if hi > lo else 1.0
    gray = [np.clip((f - lo) * scale, 0, 255).astype(np.uint8) for f in frames]
    cams, n_feat = scene_motion(gray, 1)
    shifts = np.hypot(cams[:, 0, 2], cams[:, 1, 2])
    cam_shift = float(np.nanmax(shifts)) * factor if np.isfinite(shifts).any() else 0.0
    stable = n_feat >= MIN_STABLE_FEATURES and float(np.isfinite(shifts).mean()) >= 0.8
    if camera and not stable:
        raise TrackLostError(
            f"the camera moves and no stable background was found to measure its motion by (corners followed in "
            f"{int(np.isfinite(shifts).sum())} of {len(shifts)} frames): fix the camera (a tripod), or film "
            "the pendulum in front of a textured, static background", path=path, frame=indices[0])
    if stable and np.nanmax(shifts) >= 0.5:
        h, w = frames.shape[1:]
        reg = np.empty_like(frames)
        for i, f in enumerate(frames):
            a = cams[i]
            if not np.isfinite(a).all():
                a = np.eye(2, 3)
            # the frame's pixel at a·p shows the reference's p: sample there
            reg[i] = cv2.warpAffine(f, a.astype(np.float64), (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_REPLICATE)
        frames = reg
        bg = np.median(frames, axis=0).astype(np.float32)
    else:
        cams = np.broadcast_to(np.eye(2, 3), (len(frames), 2, 3))
    movers = find_movers(frames, indices, factor, bg, thr, min_size_px)
    if not movers:
        raise TrackLostError(
            f"no moving object in frames {indices[0]}-{indices[-1]} (nothing differs from the static background "
            f"by more than {thr:.0f} gray levels): is the pendulum swinging at the start of the clip?",
            path=path, frame=indices[0])
    if bob is not None:
        if not 1 <= bob <= len(movers):
            raise TrackLostError(f"bob {bob}: there are {len(movers)} candidates ({_candidates_text(movers)})",
                                path=path, frame=indices[0])
        k, choice = bob - 1, f"candidate {bob}, as asked (bob={bob})"
    elif start_px is not None:
        d = [min(math.hypot(p[1] - start_px[0], p[2] - start_px[1]) for p in m.positions) for m in movers]
        k = int(np.argmin(d))
        choice = f"candidate {k + 1}, the one nearest the hint ({start_px[0]:.0f}, {start_px[1]:.0f}) px"
    else:
        pend = [j for j, m in enumerate(movers) if m.is_pendulum]
        if not pend:
            best = movers[0]
            raise TrackLostError(
                f"no moving object swings like a pendulum (periodic motion along a circular arc); the candidates: "
                f"{_candidates_text(movers)}: name the bob with --bob N (bob=N) or --start X,Y (start_px), e.g. "
                f"--start {best.start[0]:.0f},{best.start[1]:.0f}",
                path=path, frame=indices[0])
        k = pend[0]  # the largest swing (sorted)
        others = len(movers) - 1
        choice = (f"candidate {k + 1}, the pendulum of largest swing ({movers[k].swing:.0f} px)"
                  + (f", of {len(movers)} movers (--bob N for another)" if others else ""))
    m = movers[k]
    # where the track starts: the mover's first place, its blob's circle if it is round (as
    # the one-mover path does), back in that frame's own (camera) coordinates
    i0 = indices.index(m.positions[0][0])
    a = np.array(cams[i0], float)
    x_s, y_s = m.positions[0][1], m.positions[0][2]
    xr, yr = (x_s - 0.5 * (factor - 1)) / factor, (y_s - 0.5 * (factor - 1)) / factor
    size = float(m.size)
    fit = _start_circle(np.abs(frames[i0] - bg), thr, xr, yr, 0.5 * m.size / factor)
    if fit is not None and abs(2 * fit[2] * factor / m.size - 1) < 0.35:
        xr, yr, size = fit[0], fit[1], 2 * fit[2] * factor
    x0 = (a[0, 0] * xr + a[0, 1] * yr + a[0, 2]) * factor + 0.5 * (factor - 1)
    y0 = (a[1, 0] * xr + a[1, 1] * yr + a[1, 2]) * factor + 0.5 * (factor - 1)
    return Detection(frame=m.positions[0][0], x=float(x0), y=float(y0), size=size, positions=m.positions,
                     background=bg, factor=int(factor), changed_fraction=changed_med, candidates=tuple(movers),
                     chosen=k + 1, choice=choice, camera_shift_px=cam_shift, camera_measured=bool(stable))


def _blob_circle(blob: np.ndarray, offset: tuple[int, int] = (0, 0)) -> tuple[float, float, float] | None:
    """Least-squares circle through a blob's outline (``None`` if it is not round).

    ``blob`` (uint8) may be a region of the frame whose top left corner is ``offset``
    (``(x, y)``): the circle is in the frame's px. With at least 5 px of background around
    the blob inside the region, or the frame's own edge, the closing (5 px) and the outline
    are those of the whole frame.
    """
    from ..calibration import fit_circle

    filled = cv2.morphologyEx(blob, cv2.MORPH_CLOSE, _DISC5)
    contours, _ = cv2.findContours(filled, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=offset)
    if not contours:
        return None
    c = max(contours, key=cv2.contourArea)[:, 0, :].astype(float)
    if c.shape[0] < 12:
        return None
    cx, cy, r = fit_circle(c[:, 0], c[:, 1])
    res = np.hypot(c[:, 0] - cx, c[:, 1] - cy) - r
    if float(np.sqrt(np.mean(res**2))) > 0.1 * r:
        return None
    return cx, cy, r + 0.5  # the outline runs through the outer pixels' centres


def _bob_core(blob: np.ndarray, diff: np.ndarray, level: float = 0.5, min_fraction: float = 0.3) -> np.ndarray:
    """The bob itself within a moving blob: its part of strong contrast, without a fainter shadow.

    A shadow on the wall next to the bob moves with it and merges into its blob; it differs
    from the background by less than the bob does. The core is the connected part of the
    blob whose difference exceeds ``level`` times the blob's 95th percentile and that holds
    the most motion energy, its holes filled; it replaces the blob if the blob's part outside
    it is a quarter of the blob or more and the core covers at least ``min_fraction`` of it
    (a bob with a dark rim and a bright inside, or faint reflections, keeps its whole blob).
    """
    vals = diff[blob]
    n_blob = vals.size
    if n_blob < 8:
        return blob
    strong = (blob & (diff > level * _percentile(vals, 95))).view(np.uint8)
    n, lab = cv2.connectedComponents(strong, connectivity=8)
    if n < 2:
        return blob
    if n == 2:  # one strong part: it is the core
        core = strong
    else:
        energy = np.bincount(lab.ravel(), weights=diff.ravel(), minlength=n)[1:]
        core = (lab == int(np.argmax(energy)) + 1).view(np.uint8)
    # closed, its holes filled: a bright middle or a highlight is part of the bob
    if core.shape[1] <= 64:
        core = closed_filled(core, _DISC5)  # fill_holes(cv2.morphologyEx(core, cv2.MORPH_CLOSE, _DISC5)) > 0
    else:
        core = fill_holes(cv2.morphologyEx(core, cv2.MORPH_CLOSE, _DISC5)) > 0
    outside = np.count_nonzero(blob & ~core)
    # a faint part inside the bob's outline (a steel ball's reflections) is the bob; a faint
    # part beside it, a quarter of the blob or more, is its shadow
    if outside < 0.25 * n_blob or np.count_nonzero(core) < min_fraction * n_blob:
        return blob
    return core & blob


def _moves_in_step(two: list[tuple[int, tuple[float, float], tuple[float, float]]]) -> bool:
    """The second blob keeps its place relative to the bob: its shadow on the wall, its string.

    Two independent objects change their relative position as much as they move; a shadow
    or a reflection moves in step with the bob (its offset varies by less than a third of
    the bob's own motion).
    """
    p1 = np.array([t[1] for t in two])
    p2 = np.array([t[2] for t in two])
    motion = float(np.hypot(*p1.std(axis=0)))
    return motion > 0 and float(np.hypot(*(p2 - p1).std(axis=0))) < motion / 3


def _check_camera(frames, found, areas, factor, indices, path, value_range=None) -> None:
    """Raise if the background moves: the camera pans, drifts or is held in the hand."""
    bob: list[tuple[float, float] | None] = [None] * len(frames)
    for f in found:
        bob[f[0]] = (f[1], f[2])
    radius = 1.5 * float(np.sqrt(max(areas) / np.pi)) + 4.0 if areas else 0.0
    radius = min(radius, 0.15 * min(frames[0].shape))
    cam = camera_motion(frames, bob, radius, value_range=value_range)
    if cam.shift * factor > max(CAMERA_SHIFT_PX, CAMERA_SHIFT_FRACTION * frames[0].shape[1] * factor):
        raise CameraMoves(
            f"the camera moves: the background shifts by about ({cam.dx * factor:+.0f}, {cam.dy * factor:+.0f}) px "
            f"between frames {indices[0]} and {indices[cam.position]} (its corners, followed by optical flow): "
            "fix the camera (a tripod) or stabilise the clip first",
            path=path, frame=indices[cam.position])


def _weighted_centre(blob: np.ndarray, diff: np.ndarray) -> tuple[float, float]:
    """Centre of the pixels ``blob`` (bool), weighted by ``diff``: ``(x, y)`` px (the image moments)."""
    mom = cv2.moments(diff * blob)
    return mom["m10"] / mom["m00"], mom["m01"] / mom["m00"]


def _moving_blobs(look: LookFrames, i: int, bg: np.ndarray, thr: np.float32, box, start_px, factor: int, min_size_px: float):
    """The bob's blob among frame ``i``'s moving pixels (``|look[i] - bg| > thr``, opened), on their bounding box ``box``.

    ``box``: ``(x0, y0, x1, y1)`` of the moving pixels (:func:`~._motion.motion_boxes`).
    Returns ``((x, y, energy, area, n_candidates, second), (blob, x0, y0))`` (``x, y`` the
    difference-weighted centre in reduced px; ``second``: ``(energy, x, y)`` of the next
    strongest blob or ``None``; ``blob``: the bob's pixels, bool, on the region whose top
    left corner is ``(x0, y0)``) or ``None``.
    """
    h, w = bg.shape
    bx0, by0, bx1, by1 = box
    if bx1 <= bx0 or by1 <= by0:
        return None
    # the opening (3 px) reaches one pixel beyond the moving pixels: only there it is computed
    ox0, oy0, ox1, oy1 = max(0, bx0 - 1), max(0, by0 - 1), min(w, bx1 + 1), min(h, by1 + 1)
    m, bx, by, bw, bh = opened_motion(look.stack[i], look.inv, look.scales[i], bg, thr, ox0, oy0, ox1, oy1)  # cv2.MORPH_OPEN, _DISC3
    if bw == 0 or bh == 0:
        return None
    piece = m[by : by + bh, bx : bx + bw]
    bx, by = bx + ox0, by + oy0
    n_cc, _, stats, _ = cv2.connectedComponentsWithStats(piece, connectivity=8)
    a_max = float(stats[1, cv2.CC_STAT_AREA]) if n_cc == 2 else float(stats[1:, cv2.CC_STAT_AREA].max())
    r_merge = int(max(2, round(0.35 * math.sqrt(a_max))))
    # the bounding box, widened by the merging radius: all the dilation can reach
    x0, y0 = max(0, bx - r_merge), max(0, by - r_merge)
    x1, y1 = min(w, bx + bw + r_merge), min(h, by + bh + r_merge)
    mc = np.zeros((y1 - y0, x1 - x0), np.uint8)
    mc[by - y0 : by - y0 + bh, bx - x0 : bx - x0 + bw] = piece
    dc = abs_difference(look.stack[i], look.inv, look.scales[i], bg, y0, y1, x0, x1)  # np.abs(look.crop(i, …) - bg[…])
    min_area = 0.25 * np.pi * min_size_px**2
    if n_cc == 2:  # one piece: the bob's candidate alone (the dilation would not join it to anything)
        if a_max < min_area:
            return None
        blob = _bob_core(mc.view(bool), dc)
        x, y = _weighted_centre(blob, dc)
        return (x + x0, y + y0, float(dc[mc.view(bool)].sum()), a_max, 1, None), (blob, x0, y0)
    dil = cv2.dilate(mc, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r_merge + 1, 2 * r_merge + 1)))
    n, lab = cv2.connectedComponents(dil, connectivity=8)
    lab = lab * mc  # the groups, restricted to the moving pixels themselves
    energy = np.bincount(lab.ravel(), weights=dc.ravel(), minlength=n)[1:]
    area = np.bincount(lab.ravel(), minlength=n)[1:].astype(float)
    order = np.argsort(energy)[::-1]
    cand = [j for j in order if area[j] >= min_area]
    if not cand:
        return None
    if start_px is not None:
        cents = []
        for j in cand:
            ys, xs = np.nonzero(lab == j + 1)
            cents.append(np.hypot((xs.mean() + x0) * factor - start_px[0], (ys.mean() + y0) * factor - start_px[1]))
        near = cand[int(np.argmin(cents))]
        cand = [near] + [c for c in cand if c != near]
    j = cand[0]
    blob = _bob_core(lab == j + 1, dc)
    x, y = _weighted_centre(blob, dc)
    x, y = x + x0, y + y0
    second = None
    if len(cand) > 1:
        ys2, xs2 = np.nonzero(lab == cand[1] + 1)
        second = (float(energy[cand[1]]), float(xs2.mean()) + x0, float(ys2.mean()) + y0)
    return (x, y, float(energy[j]), float(area[j]), len(cand), second), (blob, x0, y0)


def detect_bob(
    frames: list[np.ndarray] | np.ndarray | LookFrames,
    indices: list[int],
    factor: int,
    *,
    path: str,
    start_px: tuple[float, float] | None = None,
    min_size_px: float = 4.0,
    second_object_ratio: float = 0.1,
    value_range: tuple[float, float] | None = None,
    bob: int | None = None,
    movers: bool | str = False,
) -> Detection:
    """Find the one swinging object in reduced, brightness-normalised luma frames.

    Parameters
    ----------
    frames:
        Reduced luma frames (float32, normalised by :func:`normalise_brightness`): a list,
        an array ``(n, h, w)``, or the :class:`LookFrames` they were reduced into.
    indices:
        Their frame numbers in the clip.
    factor:
        Reduction factor (full-resolution px per reduced px).
    path:
        The clip (for the error messages).
    start_px:
        A hint (full-resolution px): the mover nearest to it is the bob (always honoured).
    bob:
        The bob is candidate ``bob`` (from 1, largest swing first).
    movers:
        Tell all the movers apart (:func:`~._movers.find_movers`) on frames registered on the
        background; ``"camera"``: because the camera moved (refused if no stable background).
    min_size_px:
        Smallest bob diameter (reduced px) that counts as an object.
    second_object_ratio:
        A second blob with at least this fraction of the bob's motion energy, seen in a
        third of the frames or more and not moving in step with it (a shadow), is a second
        moving object: :class:`SeveralMovers` (the look is repeated, longer, to tell the
        movers apart).
    value_range:
        The frames' smallest and largest value, if known (a :class:`LookFrames` knows them).

    Returns
    -------
    Detection

    Raises
    ------
    TrackLostError
        No moving object; several moving objects (:class:`SeveralMovers`) or the camera moves
        (:class:`CameraMoves`), which the caller answers with a longer look (``movers``); in
        that look, a bob number beyond the candidates, or no candidate that swings like a
        pendulum (the error lists them, with a hint that selects one).
    """
    look = frames if isinstance(frames, LookFrames) else LookFrames.of(frames)
    if value_range is None and isinstance(frames, LookFrames):
        value_range = look.value_range
    stack, inv, scales = look.stack[: len(look)], look.inv, look.scales[: len(look)]
    step = max(1, len(stack) // BACKGROUND_FRAMES)
    # the per-pixel median of every step-th frame (its background), then every frame's
    # difference from it, thresholded: fused passes (._motion), each pixel read once
    bg = np.empty(stack.shape[1:], np.float32)
    counts = np.empty(len(stack), np.int64)
    boxes = np.empty((len(stack), 4), np.int64)
    # with every frame in the median (a short look), its pass also finds the moving pixels for
    # the threshold most clips have (6 levels); else, or if the noise says otherwise, a second pass
    guess = np.float32(6.0) if step == 1 else np.float32(-1.0)
    noise_sample = median_background(stack, inv, scales, step, median_network(len(range(0, len(stack), step))), bg,
                                     guess, counts, boxes)
    thr = _noise_threshold(noise_sample)
    if step != 1 or thr != 6.0:
        motion_boxes(stack, inv, scales, bg, np.float32(thr), counts, boxes)
    changed = counts / float(bg.size)
    changed_med = float(np.median(changed))
    if movers or bob is not None or start_px is not None:
        return _among_movers(look, indices, factor, bg, thr, changed_med, path, start_px, bob, min_size_px, value_range,
                             camera=movers == "camera")
    if changed_med > 0.25:
        k = int(np.argmax(changed > 0.25))
        raise CameraMoves(
            f"the whole picture moves ({100 * changed_med:.0f} % of the frame changes against the "
            "background): is the camera moving? fix the camera (a tripod) or stabilise the clip first",
            path=path, frame=indices[k])
    found: list[tuple[int, float, float, float, float, int]] = []  # (i, x, y, energy, area, n_strong)
    blobs: dict[int, tuple[np.ndarray, int, int]] = {}
    two: list[tuple[int, tuple[float, float], tuple[float, float]]] = []
    areas = []
    core_areas = []  # the bob without a shadow beside it
    for i, box in enumerate(boxes.tolist()):
        got = _moving_blobs(look, i, bg, np.float32(thr), box, start_px, factor, min_size_px)
        if got is None:
            continue
        (x, y, energy, area, n_cand, second), blob = got
        found.append((i, x, y, energy, area, n_cand))
        blobs[i] = blob
        areas.append(area)
        core_areas.append(float(blob[0].sum()))
        if second is not None and second[0] >= second_object_ratio * energy:
            two.append((i, (x * factor, y * factor), (second[1] * factor, second[2] * factor)))
    _check_camera(look, found, areas, factor, indices, path, value_range)
    if len(found) < max(3, 0.2 * len(look)) or len({f[0] for f in found}) < 3:
        raise TrackLostError(
            f"no moving object in frames {indices[0]}-{indices[-1]} (nothing differs from the static background "
            f"by more than {thr:.0f} gray levels): is the pendulum swinging at the start of the clip?",
            path=path, frame=indices[0])
    if len(two) >= max(3, len(found) / 3) and not _moves_in_step(two):
        i, p1, p2 = two[0]
        raise SeveralMovers(
            f"two moving objects, near ({p1[0]:.0f}, {p1[1]:.0f}) and ({p2[0]:.0f}, {p2[1]:.0f}) px: "
            "give start_px (--start X,Y) to say which one is the bob, or crop the clip",
            path=path, frame=indices[i])
    # the bob's size: its blob at its largest (the bob clear of where it was in the median)
    a_ref = float(np.percentile(areas, 90))
    size = 2.0 * np.sqrt(float(np.percentile(core_areas, 90)) / np.pi) * factor
    first = found[0]
    # the track starts at the first frame where the bob is seen whole
    for f in found:
        if f[4] >= 0.5 * a_ref:
            first = f
            break
    positions = tuple((indices[f[0]], f[1] * factor + 0.5 * (factor - 1), f[2] * factor + 0.5 * (factor - 1))
                      for f in found)
    k0 = found.index(first)
    x0, y0 = positions[k0][1], positions[k0][2]
    core, cx0, cy0 = blobs[first[0]]
    h, w = stack.shape[1:]
    ya, yb = max(0, cy0 - 6), min(h, cy0 + core.shape[0] + 6)  # the blob with 6 px around it (or the frame's edge)
    xa, xb = max(0, cx0 - 6), min(w, cx0 + core.shape[1] + 6)
    region = np.zeros((yb - ya, xb - xa), np.uint8)
    region[cy0 - ya : cy0 - ya + core.shape[0], cx0 - xa : cx0 - xa + core.shape[1]] = core
    fit = _blob_circle(region, (xa, ya))
    if fit is not None and abs(2 * fit[2] * factor / size - 1) < 0.25:  # a whole round bob: its outline's circle
        x0 = fit[0] * factor + 0.5 * (factor - 1)
        y0 = fit[1] * factor + 0.5 * (factor - 1)
        size = 2 * fit[2] * factor
    return Detection(
        frame=positions[k0][0], x=x0, y=y0, size=float(size), positions=positions,
        background=bg, factor=int(factor), changed_fraction=changed_med,
    )
