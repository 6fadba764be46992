"""``method="auto"``: follow the bob through the clip.

1. **detection** (:mod:`.detect`): the first :data:`~.detect.DETECT_SECONDS` are decoded as
   luma, reduced, and the moving bob found against the median background;
2. **tracking**: the clip is decoded once, as luma only: the detection look's frames are kept
   (:class:`~.io.FramePass`) and replayed before the rest is decoded. The bob's template
   is cut from the first frame it was seen in, at a working scale where it is about
   :data:`WORK_DIAMETER` px across (large bobs are tracked on a reduced copy of a small
   region, which keeps the cost per frame independent of the resolution). In each frame a
   constant-acceleration predictor (the last three positions) says where the bob will be;
   the search region is the template plus three times the recent prediction error, so it
   grows with the motion and at any frame rate (24–960 fps). The template is matched by
   normalised cross-correlation (:mod:`.match`, sub-pixel peak; near the prediction by a hill
   climb of the one-place correlation, :meth:`~.match.Matcher.near`); the peak value is the
   frame's confidence. Each match is then moved to the centre of the bob's silhouette
   (:func:`~.locate.silhouette_near`, on a reduced window of the bob's size). Rods and
   large swings (:mod:`._rod`): a bob on a rod starts at the moving blob's thickest part, not
   its centre; once a circle fitted to the track so far fixes the pivot, the predictor runs
   along the circle and a template that is not round (a rod's stub) turns with the rod; a
   static look-alike of the bob (a pivot mark) is never taken by the widened searches;
3. **one localisation for the rest**: after :data:`WARMUP_FRAMES` frames the frame-to-frame
   jitter of both tracks (template, silhouette) says which one is better; if one is
   clearly better, only it is computed from then on. With the silhouette, a frame is
   located by its silhouette near the prediction, confirmed by the template's correlation
   at that place (:meth:`~.match.Matcher.score_at`, no search); the search runs only where
   that fails;
4. **re-detection**: when the confidence falls below ``min_score`` (occlusion, an impact
   that the predictor did not foresee) the region is widened to the predicted motion, then
   to the whole frame; frames where the bob is still not found are gaps, interpolated
   later and reported. The bob is never declared gone while it is in the frame: the region
   is padded at the frame's edges, so a bob partly out of view is still matched.
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np

from ..errors import TrackLostError
from ._rod import PivotEstimate, TurningTemplate, bob_on_rod, static_lookalikes
from ._track_motion import CameraPath, track_by_motion, wants_motion
from ._track_start import as_luma, look, start
from ._trajectory import AutoTrack, predict
from .detect import DETECT_SECONDS, DETECT_SIZE
from .io import FramePass, with_opencv_threads
from .locate import jitter, silhouette_near
from .match import Matcher, match_near

__all__ = ["WORK_DIAMETER", "AutoTrack", "track_auto"]

#: The bob's diameter (px) at the working scale of the template match.
WORK_DIAMETER = 20.0
#: The silhouette track replaces the template track only if its jitter is below this
#: fraction of the template's (a template sliding along a smeared bob jitters by px; on a
#: textured background the silhouette picks up texture and the template is the better one).
SILHOUETTE_JITTER_RATIO = 0.75
#: Frames tracked both ways (template and silhouette) before the better one is chosen for the rest.
WARMUP_FRAMES = 60
#: The warm-up chooses the silhouette if its jitter is below this fraction of the template's, the
#: template if the final choice (:data:`SILHOUETTE_JITTER_RATIO`) would already choose it; in
#: between both are kept to the end.
EARLY_RATIO = 0.5
#: The motion blur's length (a property of the camera: its exposure over the frame interval) is
#: explored in every frame of the first this many (:func:`~.match.match_near`; it moves by
#: :data:`~.match.BLUR_STEP` a frame, so it settles within 8), then every
#: :data:`BLUR_EXPLORE_EVERY` frames, and where the match with the last length is poor.
BLUR_WARMUP_FRAMES = 16
BLUR_EXPLORE_EVERY = 16
#: Rows of each frame whose mean is the frame's brightness (the flicker report).
BRIGHTNESS_ROWS = 16
#: A silhouette found near the prediction is taken without a template search if the template
#: placed on it correlates at least this well (and at least ``min_score``).
FAST_SCORE = 0.5


def _mean_brightness(luma: np.ndarray, rows: slice) -> float:
    """Mean luma of the given rows of a frame (a slice: read in place, no copy)."""
    sample = luma[rows]
    return cv2.sumElems(sample)[0] / (sample.shape[0] * sample.shape[1])


def _median(v: list[float]) -> float:
    s, n = sorted(v), len(v)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def _search(matcher: Matcher, luma: np.ndarray, hist: list, pred: tuple[float, float, float], err: float,
            blur_frac: float, scores: tuple[float, float], explore: bool = True,
            last_score: float = 1.0, offset: tuple[float, float] = (0.0, 0.0), exclude=()) -> tuple[tuple | None, float, bool]:
    """The template search near the prediction; widened to the predicted motion, then to the whole frame, if the bob is not found.

    ``offset``: the template's match less the point the track follows (the silhouette
    centre), last seen: the search is centred on the prediction plus it. ``exclude``: the
    static look-alikes of the bob (:func:`~._rod.static_lookalikes`), never taken by the
    widened searches. Returns the match,
    the motion blur's length and whether the search was widened.
    """
    min_score, redetect_score = scores
    f, side = matcher.f, matcher.t.shape[0]
    px, py, speed = pred
    hit, blur_frac = match_near(matcher, luma, hist, pred, 3.0 * err / f + 2.0, blur_frac, explore, last_score, offset)
    widened = hit is None or hit[2] < min_score or hit[3]
    if widened:
        wide = matcher.at(luma, px + offset[0], py + offset[1], (4.0 * speed + 3.0 * err) / f + side, exclude=exclude)
        if wide is not None and (hit is None or wide[2] > hit[2]):
            hit = wide
        if hit is None or hit[2] < min_score or hit[3]:  # not found, or on the region's edge (the bob beyond it)
            glob = matcher.at(luma, 0.5 * luma.shape[1], 0.5 * luma.shape[0], 0.5 * max(luma.shape) / f, exclude=exclude)
            if glob is not None and glob[2] >= redetect_score and (hit is None or glob[2] > hit[2]):
                hit = glob
    return hit, blur_frac, widened


def _silhouette_first(matcher: Matcher, luma: np.ndarray, pred: tuple[float, float, float], size: float, dark: bool,
                      extents: list, min_score: float, blur: tuple[float, float] | None = None) -> tuple | None:
    """The bob's silhouette centre near the prediction, confirmed by the template's correlation there (no search).

    ``None`` (the caller searches) if there is no silhouette of the bob's size, or the
    template placed on it correlates below ``max(min_score, FAST_SCORE)``, also when smeared
    by ``blur`` (the bob's motion blur over the exposure, full-resolution px; a fast bob's
    sharp template correlates poorly with its smeared image).
    """
    got = silhouette_near(luma, pred[0], pred[1], size, pred[2], dark, _extent(extents))
    if got is None:
        return None
    need = max(min_score, FAST_SCORE)
    score = matcher.score_at(luma, got[0], got[1])
    if score is not None and score < need and blur is not None:
        score = matcher.score_at(luma, got[0], got[1], blur)
    if score is None or score < need:
        return None
    if got[2] is not None:
        extents.append(got[2])
        del extents[:-15]
    return got[0], got[1], score, False


def _extent(extents: list) -> tuple[float, float] | None:
    """The median of the recent silhouettes' half extents."""
    return (_median([e[0] for e in extents]), _median([e[1] for e in extents])) if extents else None


def _refined(luma: np.ndarray, hit: tuple | None, size: float, speed: float, dark: bool, extents: list,
             min_score: float | bool) -> tuple[tuple | None, bool]:
    """The match moved to the bob's silhouette centre (:func:`~.locate.silhouette_near`), with the bob's extent from (and kept in) ``extents``, the recent frames.

    Returns the match and whether a silhouette was found; a match below ``min_score``
    (``False``: no refinement), or one without a silhouette of the bob's size, is returned
    as it is.
    """
    if hit is None or min_score is False or hit[2] < min_score:
        return hit, False
    got = silhouette_near(luma, hit[0], hit[1], size, speed, dark, _extent(extents))
    if got is None:
        return hit, False
    if got[2] is not None:
        extents.append(got[2])
        del extents[:-15]
    return (got[0], got[1], hit[2], hit[3]), True


def _on_silhouette(raw: tuple | None, hit: tuple | None, found: bool,
                   offset: tuple[float, float]) -> tuple[tuple | None, tuple[float, float]]:
    """The frame's point on the silhouette centre's track, and the template's offset from it.

    ``raw``: the template's match; ``hit``, ``found``: :func:`_refined`'s. With a silhouette,
    its centre, and the new offset (``raw - hit``). Without one, where it would be: the match
    less the last offset (the track and the predictor follow the silhouette centre; the
    match alone would jump by the offset, and the predictor extrapolate the jump).
    """
    if found:
        assert raw is not None and hit is not None
        return hit, (raw[0] - hit[0], raw[1] - hit[1])
    if hit is None:
        return None, offset
    return (hit[0] - offset[0], hit[1] - offset[1], hit[2], hit[3]), offset


def _choose_localisation(xs: np.ndarray, ys: np.ndarray, xt: np.ndarray, yt: np.ndarray):
    """The silhouette track ``(xs, ys)`` if it jitters clearly less than the template track ``(xt, yt)``."""
    j_sil, j_tpl = jitter(xs, ys), jitter(xt, yt)
    if os.environ.get("TBEXP_DEBUG_LOCALISATION"):
        print(f"jitter silhouette {j_sil:.4f} template {j_tpl:.4f} px")
    if j_sil < SILHOUETTE_JITTER_RATIO * j_tpl:
        return xs, ys, "silhouette"
    return xt, yt, "template"


def _early_localisation(xs: np.ndarray, ys: np.ndarray, xt: np.ndarray, yt: np.ndarray) -> str:
    """After the warm-up: ``"silhouette"`` or ``"template"`` if one jitters clearly less, else ``"both"`` (decide at the end)."""
    j_sil, j_tpl = jitter(xs, ys), jitter(xt, yt)
    if os.environ.get("TBEXP_DEBUG_LOCALISATION"):
        print(f"warm-up jitter silhouette {j_sil:.4f} template {j_tpl:.4f} px")
    if j_sil < EARLY_RATIO * j_tpl:
        return "silhouette"
    return "template" if j_sil >= SILHOUETTE_JITTER_RATIO * j_tpl else "both"


def _check_lost(x: np.ndarray, frames, min_score: float, path: str) -> None:
    """Raise if the bob was not found in more than a fifth of the frames."""
    n_ok = int(np.isfinite(x).sum())
    if n_ok < 0.8 * x.size:
        first_bad = int(np.asarray(frames)[~np.isfinite(x)][0])
        raise TrackLostError(
            f"the bob was lost in {x.size - n_ok} of {x.size} frames (first at this frame; confidence below "
            f"{min_score:g}): occluded, out of the frame, or changing its appearance", path=path, frame=first_bad)


@with_opencv_threads
def track_auto(  # noqa: C901
    path: str | os.PathLike,
    *,
    start_px: tuple[float, float] | None = None,
    bob: int | None = None,
    min_score: float = 0.3,
    redetect_score: float = 0.6,
    frame_count_tolerance: int = 0,
    decoder_threads: int | None = None,
    detect_seconds: float = DETECT_SECONDS,
    n_stills: int = 4,
    mask_scale: float = 0.9,
    refine: bool = True,
    cv_threads: int | None = 1,
) -> AutoTrack:
    """Detect the swinging bob and follow it through the clip (no hints needed).

    Parameters
    ----------
    path:
        Video file.
    start_px:
        Optional hint (px): of several moving objects, the one nearest to this point (always honoured).
    bob:
        Of several moving objects (:attr:`~.detect.Detection.candidates`, largest swing first),
        candidate ``bob`` (from 1).
    min_score:
        Match confidence (normalised cross-correlation) below which the bob counts as not
        found near its predicted place (motion blur and occlusion lower it).
    redetect_score:
        The confidence a match far from the prediction (the whole-frame search) needs.
    frame_count_tolerance:
        Frames the decoder may deliver fewer than the header announces.
    decoder_threads:
        Decoder threads (``CAP_PROP_N_THREADS``).
    detect_seconds:
        Seconds of the clip's start used for the background model (up to
        :data:`~.detect.DETECT_FRAMES` of them are analysed); if nothing is seen moving,
        :data:`~.detect.DETECT_SECONDS_LONG` are tried.
    n_stills:
        Frames kept for the contact sheet.
    mask_scale:
        Diameter of the template's circular mask, relative to the bob's (0: no mask, the
        whole square template).
    refine:
        Move each match to the centroid of the bob's silhouette
        (:func:`~.locate.silhouette_centre`): not biased by motion blur, a string, a
        fainter shadow or a highlight; across the frame's edge, where the bob is cut, the
        match is kept.
    cv_threads:
        OpenCV's worker threads while tracking (:func:`~.io.opencv_threads`; the per-frame
        work is on small windows, where more threads only spin); ``None``: OpenCV's setting.

    Returns
    -------
    AutoTrack

    Raises
    ------
    VideoError, TrackLostError
        Not a video or truncated; nothing or two objects moving; a moving camera; the bob
        lost for good (names the frame).
    """
    path = os.fspath(path)
    fp = FramePass(path, None, decoder_threads, frame_count_tolerance)  # the header from its capture
    info = fp.info
    fps = info.fps if math.isfinite(info.fps) else 30.0
    n_detect = int(min(max(48, round(detect_seconds * fps)), 1200))
    fb = max(1, int(math.ceil(max(info.width, info.height) / DETECT_SIZE)))
    try:
        det = look(fp, info, n_detect, fb, start_px, bob)
    except BaseException:
        fp.close()
        raise
    if wants_motion(det):  # a small, fast bob among other movers: a streak, followed by its motion
        trk = track_by_motion(fp, det, n_stills)
        _check_lost(trk.x_px, trk.frames, min_score, path)
        return trk

    n_total = info.n_frames if info.n_frames > 0 else det.frame + 1
    if fp.pattern is not None:  # repeated frames are not delivered
        n_total //= fp.pattern.repeat
    keep = {int(round(v)) for v in np.linspace(det.frame, max(det.frame, n_total - 1), max(1, n_stills))}
    frames, xs, ys, sc, tms, bright, research = [], [], [], [], [], [], []
    xr, yr = [], []  # the template match before the silhouette refinement
    stills: dict[int, np.ndarray] = {}
    hist: list[tuple[int, float, float]] = []
    err = 0.0
    matcher = None
    template = None
    lost_run = 0
    fast = False  # the frame was located by its silhouette alone (no template search)
    offset = (0.0, 0.0)  # the template's match less the silhouette centre, in the last frame that had both
    # "both": template and silhouette in every frame until the warm-up tells which is the better
    mode = "both" if refine else "template"
    blur_frac = 0.0  # the motion blur's length, as a fraction of the frame-to-frame motion
    speed = 0.0
    extents: list[tuple[float, float]] = []  # the whole silhouette's half extents in the recent frames
    dark = True
    probe: slice | None = None  # a fixed sample of rows for the frame brightness (the flicker report)
    cam = CameraPath(det) if CameraPath.wanted(det) else None  # a moving camera: followed frame by frame
    pivot = PivotEstimate()  # the pivot from the track so far: the predictor along the circle, the template turned with the rod
    turning: TurningTemplate | None = None
    lookalikes: list[tuple[float, float, float]] = []  # static places that look like the bob (a pivot mark)
    pred: tuple[float, float, float]  # the predicted place (px) and speed (px/frame), from the second frame on
    try:
        for k, frame in fp.frames(det.frame):
            luma = as_luma(frame)
            if matcher is None:
                det = bob_on_rod(luma, det)  # a bob on a rod: the blob's thickest part, not the blob's centre
                f = max(1, int(det.size // WORK_DIAMETER))
                side = max(7, int(round(1.15 * det.size / f)) | 1)
                matcher, dark = start(luma, det, f, side, mask_scale, path, k)
                template = matcher.t
                turning = TurningTemplate(matcher, luma.shape)
                lookalikes = static_lookalikes(det, matcher, redetect_score)
                got = matcher.at(luma, det.x, det.y, 2.0)
                hit = got if got is not None and got[2] >= min_score else (det.x, det.y, 1.0, False)
            else:
                pred = pivot.predict(hist, k) or predict(hist, k)
                if pivot.centre is not None and turning is not None:
                    if turning.angle0 is None:
                        turning.angle0 = pivot.angle(det.x, det.y)
                    matcher = turning.at(pivot.angle(pred[0], pred[1]))
                speed = pred[2]
                hit = None
                if mode == "silhouette" and hist and hist[-1][0] == k - 1:
                    blur = (blur_frac * (pred[0] - hist[-1][1]), blur_frac * (pred[1] - hist[-1][2]))
                    hit = _silhouette_first(matcher, luma, pred, det.size, dark, extents, min_score, blur)
                fast = hit is not None
                if not fast:
                    explore = len(frames) < BLUR_WARMUP_FRAMES or k % BLUR_EXPLORE_EVERY == 0
                    hit, blur_frac, widened = _search(matcher, luma, hist, pred, err, blur_frac, (min_score, redetect_score),
                                                      explore, sc[-1] if sc else 1.0, offset, lookalikes)
                    if widened:
                        research.append(k)
            frames.append(k)
            tms.append(fp.times[k])
            if cam is not None:
                cam.step(luma)
            if probe is None:  # whole rows, evenly spread over the frame: read in place (a scattered sample misses the cache)
                step = luma.shape[0] // (BRIGHTNESS_ROWS + 1)
                probe = slice(step, step * (BRIGHTNESS_ROWS + 1), step) if step else slice(None)
            bright.append(_mean_brightness(luma, probe))
            raw = (np.nan, np.nan) if fast else hit
            if not fast and mode != "template":
                hit, offset = _on_silhouette(raw, *_refined(luma, hit, det.size, speed if hist else 0.0, dark, extents, min_score), offset)
            if hit is not None and hit[2] >= min_score:
                assert raw is not None  # a hit comes from the template's match (raw) or its silhouette
                if hist:
                    e = math.hypot(hit[0] - pred[0], hit[1] - pred[1])
                    err = 0.7 * err + 0.3 * e if e < 10 * err + 5 * f else err
                hist.append((k, hit[0], hit[1]))
                del hist[:-3]
                pivot.add(hit[0], hit[1])
                xs.append(hit[0])
                ys.append(hit[1])
                xr.append(raw[0])
                yr.append(raw[1])
                lost_run = 0
            else:
                xs.append(np.nan)
                ys.append(np.nan)
                xr.append(np.nan)
                yr.append(np.nan)
                lost_run += 1
            sc.append(0.0 if hit is None else max(0.0, float(hit[2])))
            if k in keep:
                stills[k] = luma.copy()
            if mode == "both" and len(frames) == WARMUP_FRAMES:
                mode = _early_localisation(np.asarray(xs), np.asarray(ys), np.asarray(xr), np.asarray(yr))
    finally:
        fp.close()
    if mode == "both":
        x, y, localisation = _choose_localisation(np.asarray(xs), np.asarray(ys), np.asarray(xr), np.asarray(yr))
    else:
        x, y = (np.asarray(xs), np.asarray(ys)) if mode == "silhouette" else (np.asarray(xr), np.asarray(yr))
        localisation = mode
    _check_lost(x, frames, min_score, path)
    camera = xi = yi = None
    if cam is not None:  # the bob in the scene's px (about a fixed pivot); the frame's are kept
        camera, xi, yi = cam.transforms, x, y
        x, y = cam.scene(x, y)
    return AutoTrack(
        info=info, frames=np.asarray(frames), x_px=x, y_px=y, score=np.asarray(sc),
        times_ms=np.asarray(tms), brightness=np.asarray(bright), detection=det, factor=f,
        template=template if template is not None else np.zeros((1, 1), np.float32), research=np.asarray(research, int), stills=stills, localisation=localisation,
        camera=camera, x_image=xi, y_image=yi, stream=fp.stream,
    )
