"""The moving blobs of the detection's look (:mod:`.detect`): the noise threshold, each
frame's blob of largest motion energy (:func:`moving_blobs`), the bob's core within it
(without its shadow) and the circle through a blob's outline."""

from __future__ import annotations

import math

import cv2
import numpy as np

from ._kernels import abs_difference, closed_filled, count_at_most, opened_motion, sample_median
from .locate import fill_holes
from .look import LookFrames

__all__ = ["DISC3", "DISC5", "noise_threshold", "percentile", "start_circle", "blob_circle", "bob_core",
           "weighted_centre", "moving_blobs"]

DISC3 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))


def noise_threshold(noise_sample: np.ndarray) -> float:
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


def percentile(vals: np.ndarray, q: float) -> float:
    """``np.percentile(vals.astype(np.float64), q)`` (its linear method, the same float64 arithmetic) by one partition.

    ``vals``: float32, one dimension, no NaN. Interpolated in float64 like numpy does for
    float64 data: numpy's own rounding for float32 data changed between releases (1.26
    interpolates in float64, 2.0-2.3 with ``q`` cast to float32, 2.4 rounds to float32), so
    this threshold is the same on every numpy that tbexp allows.
    """
    n = vals.size
    vi = (n - 1) * (q / 100)  # numpy's virtual index of the linear method
    if vi >= n - 1:
        return float(vals.max())
    lo = 0 if vi < 0 else int(np.floor(vi))
    part = np.partition(vals, (lo, lo + 1))
    a, b = float(part[lo]), float(part[lo + 1])
    t = vi - lo
    d = b - a
    return b - d * (1 - t) if t >= 0.5 else a + d * t


def start_circle(diff: np.ndarray, thr: float, x: float, y: float, r: float) -> tuple[float, float, float] | None:
    """The circle of the moving blob at ``(x, y)`` (reduced px, radius about ``r``): its outline's fit (:func:`blob_circle`), or ``None``."""
    h, w = diff.shape
    reach = int(math.ceil(2 * r + 6))
    x0, y0 = max(0, int(x) - reach), max(0, int(y) - reach)
    x1, y1 = min(w, int(x) + reach + 1), min(h, int(y) + reach + 1)
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    m = cv2.morphologyEx((diff[y0:y1, x0:x1] > thr).astype(np.uint8), cv2.MORPH_OPEN, DISC3)
    n, lab = cv2.connectedComponents(m, connectivity=8)
    if n < 2:
        return None
    j = lab[min(y1 - y0 - 1, max(0, int(round(y)) - y0)), min(x1 - x0 - 1, max(0, int(round(x)) - x0))]
    if j == 0:
        return None
    blob = fill_holes(cv2.morphologyEx((lab == j).astype(np.uint8), cv2.MORPH_CLOSE, DISC5)) > 0
    return blob_circle(blob.astype(np.uint8), (x0, y0))


def blob_circle(blob: np.ndarray, offset: tuple[int, int] = (0, 0)) -> tuple[float, float, float] | None:
    """Least-squares circle through a blob's outline (``None`` if it is not round).

    ``blob`` (uint8) may be a region of the frame whose top left corner is ``offset``
    (``(x, y)``): the circle is in the frame's px. With at least 5 px of background around
    the blob inside the region, or the frame's own edge, the closing (5 px) and the outline
    are those of the whole frame.
    """
    from ..calibration import fit_circle

    filled = cv2.morphologyEx(blob, cv2.MORPH_CLOSE, DISC5)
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


def bob_core(blob: np.ndarray, diff: np.ndarray, level: float = 0.5, min_fraction: float = 0.3) -> np.ndarray:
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
    strong = (blob & (diff > level * percentile(vals, 95))).view(np.uint8)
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
        core = closed_filled(core, DISC5)  # fill_holes(cv2.morphologyEx(core, cv2.MORPH_CLOSE, DISC5)) > 0
    else:
        core = fill_holes(cv2.morphologyEx(core, cv2.MORPH_CLOSE, DISC5)) > 0
    outside = np.count_nonzero(blob & ~core)
    # a faint part inside the bob's outline (a steel ball's reflections) is the bob; a faint
    # part beside it, a quarter of the blob or more, is its shadow
    if outside < 0.25 * n_blob or np.count_nonzero(core) < min_fraction * n_blob:
        return blob
    return core & blob


def weighted_centre(blob: np.ndarray, diff: np.ndarray) -> tuple[float, float]:
    """Centre of the pixels ``blob`` (bool), weighted by ``diff``: ``(x, y)`` px (the image moments)."""
    mom = cv2.moments(diff * blob)
    return mom["m10"] / mom["m00"], mom["m01"] / mom["m00"]


def moving_blobs(look: LookFrames, i: int, bg: np.ndarray, thr: np.float32, box, start_px, factor: int, min_size_px: float):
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
    m, bx, by, bw, bh = opened_motion(look.stack[i], look.inv, look.scales[i], bg, thr, ox0, oy0, ox1, oy1)  # cv2.MORPH_OPEN, DISC3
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
        blob = bob_core(mc.view(bool), dc)
        x, y = weighted_centre(blob, dc)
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
    blob = bob_core(lab == j + 1, dc)
    x, y = weighted_centre(blob, dc)
    x, y = x + x0, y + y0
    second = None
    if len(cand) > 1:
        ys2, xs2 = np.nonzero(lab == cand[1] + 1)
        second = (float(energy[cand[1]]), float(xs2.mean()) + x0, float(ys2.mean()) + y0)
    return (x, y, float(energy[j]), float(area[j]), len(cand), second), (blob, x0, y0)
