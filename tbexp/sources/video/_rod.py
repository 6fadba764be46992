"""Rods, visible pivots and large swings (:mod:`.track`).

- :func:`bob_on_rod`: a bob on a rod (or any thin attachment that moves with it) makes one
  moving blob with the rod; the background model's blob centre then lies on the rod. The bob
  is the blob's thickest part: the ridge of its distance transform (the inscribed circle),
  and its diameter is twice that distance;
- :class:`PivotEstimate`: the pivot found while tracking, from a circle fitted to the track
  so far, once the arc spans enough of the circle to fix it. With it the predictor runs along
  the circle (:meth:`PivotEstimate.predict`: constant angular acceleration of the unwrapped
  angle, the radius kept) instead of a straight line, and the bob's appearance turns with
  the rod (:class:`TurningTemplate`);
- :class:`TurningTemplate`: the bob's template turned about its centre by the rod's angle
  since the template was cut (a rod, a stub of it or a mark on the bob turn with the
  pendulum), one :class:`~.match.Matcher` per :data:`TURN_STEP_DEG`, made when first needed;
- a pivot mark (a dot the bob's colour and size) matches the bob's template as well as the
  bob: it is told from the bob because it does not move. A match within a bob's size of the
  fitted pivot is never the bob (:meth:`PivotEstimate.is_pivot`).
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np

from ..calibration import fit_circle
from ._blobs import DISC3
from .detect import Detection
from .locate import fill_holes
from .look import normalise_brightness
from .match import Matcher, reduce_block

__all__ = ["ROD_RATIO", "ROD_SHIFT_RATIO", "TURN_STEP_DEG", "PIVOT_MIN_SPAN_DEG", "LOOKALIKE_SCORE", "bob_on_rod", "static_lookalikes", "PivotEstimate",
           "TurningTemplate"]

#: The blob's inscribed diameter below this fraction of its area's diameter: a thin part
#: (a rod) is attached to the bob, and the bob is the blob's thickest part.
ROD_RATIO = 0.85
#: The rod pulls the detection off the bob by at least this fraction of the detection's size
#: (measured: 1.8 and 2.3 for balls on long rods); a shorter move is within the bob itself (a
#: disc bob on a texture that cut its blob in patches: 0.56) and the detection stays.
ROD_SHIFT_RATIO = 0.75
#: The blob is the pixels whose difference from the background exceeds this fraction of its strongest (and 6 noise σ).
MASK_LEVEL = 0.2
#: ... and its part beyond the bob is at most this fraction of the bob's radius thick (half its mean width).
ROD_THICKNESS = 0.45
#: A blob smaller than this (reduced px across) is looked at in the full-resolution frame.
SMALL_BLOB = 16.0
#: ... and at least this many of the bob's radii long.
ROD_LENGTH = 2.0
#: The template is turned in steps of this many degrees.
TURN_STEP_DEG = 3.0
#: The pivot is taken from the track once the arc spans this many degrees about the fitted centre.
PIVOT_MIN_SPAN_DEG = 25.0
#: ... and the points scatter about the circle by less than this fraction of its radius.
PIVOT_MAX_SCATTER = 0.01
#: A template that correlates with itself turned by :data:`SYMMETRY_TURN_DEG` at least this
#: well looks the same at any angle (a plain ball, a ball with a central mark): it is not turned.
SYMMETRIC_SCORE = 0.94
SYMMETRY_TURN_DEG = 30.0
#: Frames between refits of the pivot.
PIVOT_REFIT_EVERY = 25
#: The latest this many points are kept ...
PIVOT_POINTS = 2000
#: ... and about this many of them, evenly spread, make the fit.
PIVOT_FIT_POINTS = 400
#: A place of the static background (the detection's median) where the bob's template
#: correlates at least this well is a look-alike of the bob that does not move (a pivot mark
#: of the bob's colour and size): the re-detection's searches never take it for the bob.
LOOKALIKE_SCORE = 0.6
#: At most this many look-alikes are kept (the best).
LOOKALIKES = 8


def static_lookalikes(det: Detection, matcher: Matcher, score: float = LOOKALIKE_SCORE) -> list[tuple[float, float, float]]:
    """Places of the static background that look like the bob: ``(x, y, radius)`` full-resolution px, for :meth:`~.match.Matcher.at`'s ``exclude``.

    The template (working scale) is taken to the detection's scale and matched over its median
    background (the bob, which moves, is not in it); each peak of at least ``score`` away from
    the bob's own path in the look (a small swing leaves the bob in the median) is a
    look-alike, excluded within the bob's diameter.
    """
    fd, f = det.factor, matcher.f
    k = f / fd
    t = matcher.t if k == 1 else cv2.resize(matcher.t, None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
    if min(t.shape) < 3:
        return []
    bg = np.ascontiguousarray(det.background, np.float32)
    if bg.shape[0] < t.shape[0] or bg.shape[1] < t.shape[1]:
        return []
    res = cv2.matchTemplate(bg, np.ascontiguousarray(t, np.float32), cv2.TM_CCOEFF_NORMED)
    res[~np.isfinite(res)] = -1.0
    out: list[tuple[float, float, float]] = []
    half = 0.5 * (t.shape[0] - 1)
    for _ in range(LOOKALIKES):
        _, top, _, (ix, iy) = cv2.minMaxLoc(res)
        if top < score:
            break
        x, y = (ix + half) * fd + 0.5 * (fd - 1), (iy + half) * fd + 0.5 * (fd - 1)
        # not on the bob's own path: a small swing leaves the bob itself in the median background
        if not any(math.hypot(x - px, y - py) < det.size for _, px, py in det.positions):
            out.append((float(x), float(y), float(det.size)))
        r = int(math.ceil(t.shape[0]))
        res[max(0, iy - r) : iy + r + 1, max(0, ix - r) : ix + r + 1] = -1.0
    return out


def bob_on_rod(luma: np.ndarray, det: Detection) -> Detection:
    """The detection moved to the bob itself if its blob is a bob with a rod; else ``det`` as it is.

    The frame of the detection is reduced and normalised as the detection's frames were,
    differenced from its background and thresholded at :data:`MASK_LEVEL` of the blob's strongest difference (a highlight, a
    reflection and a dark rim are all the bob; holes filled);
    of the blob under the detection's centre (or the nearest), the distance transform's ridge
    (the points within a pixel of its maximum) is the bob's centre, twice the maximum its
    diameter. Only if that diameter is below :data:`ROD_RATIO` of the detection's size (a
    round or motion-smeared bob fills its blob), the rest of the blob holds a long thin piece
    (the rod) and the bob lies a quarter of its diameter or more from the detection's centre
    (a ball whose string did not pull the blob's centre off it keeps its detection), is the
    detection replaced. A blob of fewer than :data:`SMALL_BLOB` reduced px is looked at in the
    full-resolution frame (the detection's background taken to it).
    """
    f = det.factor
    if f > 1 and det.size / f < SMALL_BLOB:  # a blob of a few reduced px (a small bob's rod is under a px there): at full resolution
        h0, w0 = det.background.shape
        red = normalise_brightness(luma)
        bg = cv2.resize(det.background, (w0 * f, h0 * f), interpolation=cv2.INTER_LINEAR)
        f = 1
    else:
        red = normalise_brightness(reduce_block(luma, f))
        bg = det.background
    h, w = min(red.shape[0], bg.shape[0]), min(red.shape[1], bg.shape[1])
    diff = np.abs(red[:h, :w] - bg[:h, :w])
    cx, cy = (det.x - 0.5 * (f - 1)) / f, (det.y - 0.5 * (f - 1)) / f
    r0 = max(3, int(round(det.size / f)))
    ya, yb, xa, xb = max(0, int(cy) - r0), min(h, int(cy) + r0 + 1), max(0, int(cx) - r0), min(w, int(cx) + r0 + 1)
    if yb <= ya or xb <= xa:
        return det
    noise = 6.0 * 1.4826 * float(np.median(diff[::2, ::2]))  # 6 σ of the frame's difference (most of it is background)
    level = max(6.0, noise, MASK_LEVEL * float(diff[ya:yb, xa:xb].max()))
    mask = (diff > level).astype(np.uint8)
    n, lab = cv2.connectedComponents(mask, connectivity=8)
    near = lab[ya:yb, xa:xb]
    if n < 2 or not near.any():
        return det
    ys, xs = np.nonzero(near)
    j = int(near[ys, xs][np.argmin(np.hypot(xs + xa - cx, ys + ya - cy))])
    blob = fill_holes(cv2.morphologyEx((lab == j).astype(np.uint8), cv2.MORPH_CLOSE, DISC3))  # a highlight, reflections: the bob
    dist = _distance(blob)
    dmax = float(dist.max())
    diameter = 2.0 * dmax * f
    if not diameter < ROD_RATIO * det.size or dmax < 1.5:
        return det
    ry, rx = np.nonzero(dist >= dmax - 1.0)
    wts = dist[ry, rx] - (dmax - 1.0) + 1e-3
    bx, by = float((rx * wts).sum() / wts.sum()), float((ry * wts).sum() / wts.sum())
    # the blob beyond the bob must hold a rod: a long thin piece (a blob that is only a part of a
    # ball, or pieces as thick as its thickest, is not a bob with a rod)
    dd = np.hypot(np.arange(w)[None, :] - bx, np.arange(h)[:, None] - by)
    rest = (blob.astype(bool) & (dd > 1.5 * dmax + 1.0)).astype(np.uint8)
    n_rest, lab_rest, stats, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
    if n_rest < 2:
        return det
    rod = (lab_rest == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)
    pts = cv2.findNonZero(rod)
    length = max(cv2.minAreaRect(pts)[1])
    width = float(np.count_nonzero(rod)) / max(length, 1.0)  # its mean width (the junctions, a blurred end do not count much)
    if length < ROD_LENGTH * dmax or width > 2.0 * ROD_THICKNESS * dmax:
        return det
    # the bob's silhouette, the ridge's disc: its centre from the blob's pixels within it (sub-pixel)
    # its size: the area of the disc around it, each pixel counted by its difference over the
    # bob's full contrast (the antialiased or blurred edge in part)
    disc = dd <= dmax + 2.0
    inner = dd <= 0.7 * dmax
    full = float(np.percentile(diff[inner], 90)) if np.any(inner) else 0.0
    if full > 0:
        diameter = 2.0 * math.sqrt(float((np.minimum(diff / full, 1.0) * disc).sum()) / math.pi) * f
    # its centre: the blob's pixels within the ridge's disc, weighted by their difference
    core = blob.astype(bool) & (dd <= dmax + 0.5)
    wd = diff * core
    sw = float(wd.sum())
    if sw > 0:
        yy, xx = np.nonzero(core)
        bx, by = float((xx * wd[yy, xx]).sum() / sw), float((yy * wd[yy, xx]).sum() / sw)
    x, y = bx * f + 0.5 * (f - 1), by * f + 0.5 * (f - 1)
    shift = math.hypot(x - det.x, y - det.y)
    if shift < 0.25 * diameter or shift < ROD_SHIFT_RATIO * det.size:  # on the bob already (a ball on a string)
        return det
    return dataclasses.replace(det, x=x, y=y, size=float(diameter))


def _distance(mask: np.ndarray) -> np.ndarray:
    """Each pixel's distance to the nearest pixel outside ``mask`` (uint8; beyond the frame's edge is outside)."""
    return cv2.distanceTransform(cv2.copyMakeBorder(mask, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=0), cv2.DIST_L2, 5)[1:-1, 1:-1]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class PivotEstimate:
    """The pivot from the track so far (a circle fit), refitted every :data:`PIVOT_REFIT_EVERY` frames.

    ``centre`` is ``None`` until the arc spans :data:`PIVOT_MIN_SPAN_DEG` with a scatter below
    :data:`PIVOT_MAX_SCATTER` of the radius, and the centre lies above the arc's lowest
    point (a hanging pendulum).
    """

    def __init__(self) -> None:
        self.centre: tuple[float, float] | None = None
        self.radius = 0.0
        self._pts: list[tuple[float, float]] = []
        self._since = 0

    def add(self, x: float, y: float) -> None:
        self._pts.append((x, y))
        self._since += 1
        if self._since >= PIVOT_REFIT_EVERY and len(self._pts) >= 10:
            self._since = 0
            del self._pts[:-PIVOT_POINTS]
            self._refit()

    def _refit(self) -> None:
        p = np.asarray(self._pts[:: max(1, len(self._pts) // PIVOT_FIT_POINTS)], float)  # a sample along the track
        x, y = p[:, 0], p[:, 1]
        if float(np.ptp(x)) + float(np.ptp(y)) < 4.0:
            return
        try:
            cx, cy, r = fit_circle(x, y, iterations=10)
        except (ValueError, np.linalg.LinAlgError):
            return
        if not (math.isfinite(cx) and math.isfinite(cy) and r > 0):
            return
        ang = np.unwrap(np.arctan2(x - cx, y - cy))
        span = math.degrees(float(np.ptp(ang)))
        scatter = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2)))
        if span >= PIVOT_MIN_SPAN_DEG and scatter <= PIVOT_MAX_SCATTER * r + 0.5 and cy < float(np.max(y)):
            self.centre, self.radius = (float(cx), float(cy)), float(r)

    def angle(self, x: float, y: float) -> float:
        """The angle about the pivot (rad, zero below it, positive to the image right)."""
        assert self.centre is not None
        return math.atan2(x - self.centre[0], y - self.centre[1])

    def predict(self, hist: list[tuple[int, float, float]], k: int) -> tuple[float, float, float] | None:
        """The position at frame ``k`` along the circle (constant angular acceleration of the last three angles), and the speed (px/frame); ``None`` without a pivot or three consecutive frames."""
        if self.centre is None or len(hist) < 3 or hist[-1][0] - hist[-3][0] != 2 or k - hist[-1][0] != 1:
            return None
        cx, cy = self.centre
        a1, a2, a3 = (self.angle(h[1], h[2]) for h in (hist[-1], hist[-2], hist[-3]))
        d1, d2 = _wrap(a1 - a2), _wrap(a2 - a3)
        a = a1 + 2 * d1 - d2  # 3 a1 - 3 a2 + a3, unwrapped
        r = math.hypot(hist[-1][1] - cx, hist[-1][2] - cy)
        speed = math.hypot(hist[-1][1] - hist[-2][1], hist[-1][2] - hist[-2][2])
        return cx + r * math.sin(a), cy + r * math.cos(a), speed

    def is_pivot(self, x: float, y: float, size: float) -> bool:
        """A place within a bob's ``size`` of the pivot (the pivot mark, which does not move)."""
        return self.centre is not None and math.hypot(x - self.centre[0], y - self.centre[1]) < size


class TurningTemplate:
    """The bob's :class:`~.match.Matcher` turned with the rod: one per :data:`TURN_STEP_DEG` of the rod's angle since the template was cut."""

    def __init__(self, base: Matcher, shape: tuple[int, int]):
        self.base = base
        self.shape = shape
        self.angle0: float | None = None  # the rod's angle when the template was cut
        self._turned: dict[int, Matcher] = {0: base}
        self.turns = self._self_correlation(SYMMETRY_TURN_DEG) < SYMMETRIC_SCORE  # else it looks the same at any angle

    def _self_correlation(self, deg: float) -> float:
        """The masked correlation of the template with itself turned by ``deg``."""
        b, other = self.base, self._turn(deg)
        m = np.ones_like(b.t) if b.mask is None or other.mask is None else np.minimum(b.mask, other.mask)
        w = m > 0.5
        if w.sum() < 9:
            return 1.0
        a, c = b.t[w] - b.t[w].mean(), other.t[w] - other.t[w].mean()
        den = float(np.sqrt((a * a).sum() * (c * c).sum()))
        return float((a * c).sum() / den) if den > 0 else 1.0

    def at(self, angle: float | None) -> Matcher:
        """The matcher for the rod at ``angle`` (rad about the pivot; ``None``: the template as cut)."""
        if angle is None or self.angle0 is None or not self.turns:
            return self.base
        key = int(round(math.degrees(_wrap(angle - self.angle0)) / TURN_STEP_DEG)) % int(round(360 / TURN_STEP_DEG))
        got = self._turned.get(key)
        if got is None:
            got = self._turned[key] = self._turn(key * TURN_STEP_DEG)
        return got

    def _turn(self, deg: float) -> Matcher:
        b = self.base
        side = b.t.shape[0]
        c = 0.5 * (side - 1)
        # the angle about the pivot grows counter-clockwise on the screen (x right, y down, θ from
        # the downward vertical towards +x): the image turns by −θ in OpenCV's sense (+ = counter-clockwise)
        rot = cv2.getRotationMatrix2D((c, c), deg, 1.0)
        t = cv2.warpAffine(b.t, rot, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        m = None if b.mask is None else cv2.warpAffine(b.mask, rot, (side, side), flags=cv2.INTER_LINEAR,
                                                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return Matcher(np.ascontiguousarray(t, np.float32), b.f, self.shape, None if m is None else np.ascontiguousarray(m, np.float32))
