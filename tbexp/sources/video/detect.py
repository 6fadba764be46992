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
from ._blobs import blob_circle, moving_blobs, noise_threshold, start_circle
from ._kernels import median_background, median_network, motion_boxes
from .camera import camera_motion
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
    fit = start_circle(np.abs(frames[i0] - bg), thr, xr, yr, 0.5 * m.size / factor)
    if fit is not None and abs(2 * fit[2] * factor / m.size - 1) < 0.35:
        xr, yr, size = fit[0], fit[1], 2 * fit[2] * factor
    x0 = (a[0, 0] * xr + a[0, 1] * yr + a[0, 2]) * factor + 0.5 * (factor - 1)
    y0 = (a[1, 0] * xr + a[1, 1] * yr + a[1, 2]) * factor + 0.5 * (factor - 1)
    return Detection(frame=m.positions[0][0], x=float(x0), y=float(y0), size=size, positions=m.positions,
                     background=bg, factor=int(factor), changed_fraction=changed_med, candidates=tuple(movers),
                     chosen=k + 1, choice=choice, camera_shift_px=cam_shift, camera_measured=bool(stable))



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
    thr = noise_threshold(noise_sample)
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
        got = moving_blobs(look, i, bg, np.float32(thr), box, start_px, factor, min_size_px)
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
    fit = blob_circle(region, (xa, ya))
    if fit is not None and abs(2 * fit[2] * factor / size - 1) < 0.25:  # a whole round bob: its outline's circle
        x0 = fit[0] * factor + 0.5 * (factor - 1)
        y0 = fit[1] * factor + 0.5 * (factor - 1)
        size = 2 * fit[2] * factor
    return Detection(
        frame=positions[k0][0], x=x0, y=y0, size=float(size), positions=positions,
        background=bg, factor=int(factor), changed_fraction=changed_med,
    )
