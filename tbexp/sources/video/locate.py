"""Sub-pixel localisation: the paper's darkness centroid and the template match of ``auto``.

- :func:`smooth_window`, :func:`locate_point` — paper appendix A3: σ = 2 px Gaussian
  smoothing, then the darkness-weighted centroid of the dark tracking point;
- :func:`match_template` — ``method="auto"``: normalised cross-correlation
  (``cv2.TM_CCOEFF_NORMED``, invariant to brightness gain and offset, so lighting flicker
  does not move the peak) of the bob's template over a search region, the peak refined to
  sub-pixel by a parabola through its neighbours in x and in y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ._kernels import silhouette

__all__ = ["SILHOUETTE_DIAMETER", "PointLocation", "smooth_window", "locate_point", "Match", "match_template", "BlobCentre", "silhouette_centre", "silhouette_near", "jitter", "fill_holes"]

#: The bob's diameter (px) in the reduced window where its silhouette is measured.
SILHOUETTE_DIAMETER = 48.0


@dataclass(frozen=True)
class PointLocation:
    """The tracking point found in one window.

    Attributes
    ----------
    x, y:
        Sub-pixel position in window coordinates (px; pixel centres at integers).
    contrast:
        Ball level minus the point's darkest level in the smoothed window (gray levels).
    area:
        Pixels of the dark blob (darker than half-way).
    touches_border:
        The dark blob reaches the window's edge (the point is leaving the window).
    """

    x: float
    y: float
    contrast: float
    area: int
    touches_border: bool


def smooth_window(region: np.ndarray, sigma: float = 2.0) -> np.ndarray:
    """2-D Gaussian smoothing (σ in px) as float32; ``sigma <= 0`` returns a float copy."""
    region = np.asarray(region, np.float32)
    if sigma <= 0:
        return region.copy()
    return cv2.GaussianBlur(region, (0, 0), float(sigma), borderType=cv2.BORDER_REFLECT)


def locate_point(window: np.ndarray, *, method: str = "centroid", min_contrast: float = 15.0) -> PointLocation | None:
    """Sub-pixel location of the dark tracking point in a (smoothed) window.

    Parameters
    ----------
    window:
        Smoothed grayscale window, bright ball around a dark point.
    method:
        ``"centroid"``: the centroid of the darkness ``(thr − I)`` over the connected dark
        blob around the minimum, ``thr`` half-way between the minimum and the ball level
        (80th percentile of the window). ``"quadratic"``: vertex of a least-squares 2-D
        quadratic over the 5×5 pixels around the minimum.
    min_contrast:
        Below this contrast (gray levels) there is no point: returns ``None``.

    Returns
    -------
    PointLocation or None
    """
    win = np.asarray(window, np.float32)
    h, w = win.shape
    flat = win.ravel()
    k = int(np.argmin(flat))
    vmin = float(flat[k])
    white = float(np.partition(flat, int(0.8 * (flat.size - 1)))[int(0.8 * (flat.size - 1))])
    contrast = white - vmin
    if not contrast >= min_contrast:
        return None
    iy, ix = divmod(k, w)
    thr = vmin + 0.5 * contrast
    mask = (win < thr).astype(np.uint8)
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    comp = labels == labels[iy, ix]
    area = int(comp.sum())
    touches = bool(comp[0, :].any() or comp[-1, :].any() or comp[:, 0].any() or comp[:, -1].any())
    if method == "centroid":
        ys, xs = np.nonzero(comp)
        wts = thr - win[ys, xs]
        sw = float(wts.sum())
        x, y = float((wts * xs).sum() / sw), float((wts * ys).sum() / sw)
    elif method == "quadratic":
        if not (2 <= ix < w - 2 and 2 <= iy < h - 2):
            x, y = float(ix), float(iy)
        else:
            dy, dx = np.mgrid[-2:3, -2:3]
            z = win[iy - 2 : iy + 3, ix - 2 : ix + 3].ravel().astype(float)
            dx, dy = dx.ravel().astype(float), dy.ravel().astype(float)
            a = np.column_stack([np.ones_like(dx), dx, dy, dx * dx, dx * dy, dy * dy])
            c, *_ = np.linalg.lstsq(a, z, rcond=None)
            hess = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
            try:
                off = np.linalg.solve(hess, -c[1:3])
            except np.linalg.LinAlgError:
                off = np.zeros(2)
            if not np.all(np.isfinite(off)) or np.max(np.abs(off)) > 2.0:
                off = np.clip(np.nan_to_num(off), -2.0, 2.0)
            x, y = ix + float(off[0]), iy + float(off[1])
    else:
        raise ValueError(f"method must be 'centroid' or 'quadratic', got {method!r}")
    return PointLocation(x, y, contrast, area, touches)


@dataclass(frozen=True)
class Match:
    """The template's best placement in a search region.

    Attributes
    ----------
    x, y:
        Sub-pixel position of the template's centre in region coordinates (px).
    score:
        Peak normalised cross-correlation (−1…1): the match confidence.
    on_border:
        The peak lies on the region's border (the bob may lie outside it).
    """

    x: float
    y: float
    score: float
    on_border: bool


def _parabola(fm: float, f0: float, fp: float) -> float:
    den = fm - 2.0 * f0 + fp
    if not den < 0:
        return 0.0
    off = 0.5 * (fm - fp) / den
    return float(min(0.5, max(-0.5, off)))


def match_template(region: np.ndarray, template: np.ndarray, mask: np.ndarray | None = None) -> Match | None:
    """Where ``template`` sits in ``region``: normalised cross-correlation, sub-pixel peak.

    Parameters
    ----------
    region:
        Search region (float32, 2-D), at least as large as the template.
    template:
        The bob's appearance (float32, 2-D, odd sides).
    mask:
        Weights of the template's pixels (float32, same shape; e.g. a disc over the bob):
        the background in the template's corners, which does not move with the bob, is
        left out.

    Returns
    -------
    Match or None
        ``None`` if the region is smaller than the template.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:40, 0:40].astype(np.float32)
    >>> img = 100 + 80 * np.exp(-((xx - 21.3) ** 2 + (yy - 17.6) ** 2) / 18).astype(np.float32)
    >>> tpl = (100 + 80 * np.exp(-((xx[:15, :15] - 7) ** 2 + (yy[:15, :15] - 7) ** 2) / 18)).astype(np.float32)
    >>> m = match_template(img, tpl)
    >>> round(m.x, 1), round(m.y, 1)
    (21.3, 17.6)
    """
    th, tw = template.shape
    rh, rw = region.shape
    if rh < th or rw < tw:
        return None
    if mask is None:
        res = cv2.matchTemplate(region, template, cv2.TM_CCOEFF_NORMED)
    else:
        res = cv2.matchTemplate(region, template, cv2.TM_CCOEFF_NORMED, mask=mask)
        res[~np.isfinite(res)] = -1.0  # a flat window has no correlation
    return peak(res, th, tw)


def peak(res: np.ndarray, th: int, tw: int) -> Match:
    """The :class:`Match` at the maximum of a correlation map ``res`` of a ``th × tw`` template (sub-pixel parabola)."""
    _, score, _, (ix, iy) = cv2.minMaxLoc(res)
    h, w = res.shape
    dx = _parabola(res[iy, ix - 1], res[iy, ix], res[iy, ix + 1]) if 0 < ix < w - 1 else 0.0
    dy = _parabola(res[iy - 1, ix], res[iy, ix], res[iy + 1, ix]) if 0 < iy < h - 1 else 0.0
    border = ix == 0 or iy == 0 or ix == w - 1 or iy == h - 1
    return Match(ix + dx + 0.5 * (tw - 1), iy + dy + 0.5 * (th - 1), float(score), bool(border and (w > 1 or h > 1)))


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (uint8) with its holes filled: all that is not reachable from the border outside it."""
    outside = (np.asarray(mask) == 0).view(np.uint8)
    flood = cv2.copyMakeBorder(outside, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=1)
    cv2.floodFill(flood, None, (0, 0), 2)
    return (flood[1:-1, 1:-1] != 2).view(np.uint8)


@dataclass(frozen=True)
class BlobCentre:
    """The bob's centre from its silhouette (:func:`silhouette_centre`).

    Attributes
    ----------
    x, y:
        Centroid of the silhouette (px, window coordinates).
    area:
        Its area (px, soft weights).
    clipped:
        ``(left, right, top, bottom)``: the silhouette reaches that side of the window.
    half_extent:
        Half its longest chord along x and along y (px).
    """

    x: float
    y: float
    area: float
    clipped: tuple[bool, bool, bool, bool]
    half_extent: tuple[float, float]


_DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
_SQUARE3 = np.ones((3, 3), np.uint8)
_ELEMENTS = {5: _DISC5}


def silhouette_centre(window: np.ndarray, *, dark: bool = True, open_px: int = 5,
                      cut: tuple[bool, bool, bool, bool] = (False, False, False, False),
                      half_extent: tuple[float, float] | None = None, ring_px: int = 5) -> BlobCentre | None:
    """Centroid of the bob's filled silhouette in a window around it (motion blur, highlight, string, shadow).

    The window's bright level is its 80th percentile (the wall around the bob), the bob's
    level its 3rd percentile; a pixel's weight is its darkness between the two, clipped to
    0…1. The silhouette is the part darker than half-way that contains the window's centre
    region, opened by an ``open_px`` disc (a thin string attached to the bob is cut off)
    and with its holes filled (a highlight is part of the bob). A shadow fainter than
    half-way, a string and a highlight so do not move the centroid; a motion-blurred bob
    (smeared along its path, symmetrically about its mid-exposure place) is found at that
    place, which a round template cannot tell along the smear.

    Parameters
    ----------
    window:
        Luma around the bob (float32), the bob roughly centred.
    dark:
        The bob is darker than its surroundings (else brighter).
    open_px:
        Diameter of the opening (px); 0 for none.
    cut:
        ``(left, right, top, bottom)``: the window's sides where the image ends. A bob
        reaching past such a side is partly unseen; across it, the centre lies half the
        bob's extent (``half_extent``) in from the far end of its longest chord across the
        side, so it is not pulled into the image.
    half_extent:
        ``(x, y)``: half the whole silhouette's longest chord along x and along y (px; its
        :attr:`BlobCentre.half_extent` in frames where it was in view; a bob smeared along
        the side keeps its extent across it). Without it a cut silhouette gives its plain
        centroid.

    Returns
    -------
    BlobCentre or None
        ``None`` if the window has no contrast or no silhouette at its centre.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:61, 0:61]
    >>> img = np.where((xx - 31.5) ** 2 + (yy - 28.0) ** 2 <= 144, 60.0, 220.0).astype(np.float32)
    >>> img[17:40, 30] = 20.0  # a string through the bob and beyond
    >>> c = silhouette_centre(img)
    >>> round(c.x, 1), round(c.y, 1)
    (31.5, 28.0)
    >>> whole = silhouette_centre(img).half_extent
    >>> c = silhouette_centre(img[:36], cut=(False, False, False, True), half_extent=whole)  # cut by the image's end
    >>> round(c.x, 1), round(c.y, 1)
    (31.5, 28.0)
    """
    win = np.ascontiguousarray(window, np.float32)
    got = _centre(win, 0, win.shape[0], 0, win.shape[1], dark, open_px, cut, half_extent, ring_px)
    return None if got is None else BlobCentre(*got)


def _element(open_px: int) -> np.ndarray:
    """The opening's structuring element: an ``open_px`` disc (1×1, no opening, for ``open_px <= 1``)."""
    el = _ELEMENTS.get(open_px)
    if el is None:
        el = _ELEMENTS[open_px] = (cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px)) if open_px > 1
                                   else np.ones((1, 1), np.uint8))
    return el


def _centre(img: np.ndarray, y0: int, y1: int, x0: int, x1: int, dark: bool, open_px: int,
            cut: tuple[bool, bool, bool, bool], half_extent: tuple[float, float] | None, ring_px: int):
    """:func:`silhouette_centre` of the window ``img[y0:y1, x0:x1]`` (``img`` C-contiguous float32 or uint8, read in place) as the tuple of its :class:`BlobCentre` (window coordinates), or ``None``."""
    h, w = y1 - y0, x1 - x0
    found, x, y, s, bx0, bx1, by0, by1, ex, ey = silhouette(img, y0, y1, x0, x1, dark, img.dtype == np.uint8, _element(open_px),
                                                           _DISC5 if ring_px >= 5 else _SQUARE3, max(open_px // 2, 2) + 1)
    if not found:
        return None
    clipped = (bx0 == 0, bx1 == w - 1, by0 == 0, by1 == h - 1)
    extent = (float(ex), float(ey))
    if half_extent is not None:
        if cut[0] and clipped[0] and not clipped[1]:
            x = -0.5 + 2 * extent[0] - half_extent[0]
        elif cut[1] and clipped[1] and not clipped[0]:
            x = w - 0.5 - 2 * extent[0] + half_extent[0]
        if cut[2] and clipped[2] and not clipped[3]:
            y = -0.5 + 2 * extent[1] - half_extent[1]
        elif cut[3] and clipped[3] and not clipped[2]:
            y = h - 0.5 - 2 * extent[1] + half_extent[1]
    return x, y, s, clipped, extent


def _span(c: float, half: float, n: int, g: int) -> tuple[int, int]:
    """``[lo, hi)`` around ``c`` within ``0…n``, its length a multiple of ``g`` (the frame's edge kept)."""
    lo, hi = max(0, int(math.floor(c - half))), min(n, int(math.ceil(c + half)) + 1)
    extra = (hi - lo) % g
    return (lo + extra, hi) if hi == n else (lo, hi - extra)


def silhouette_near(luma: np.ndarray, x: float, y: float, size: float, speed: float, dark: bool,
                    extent: tuple[float, float] | None) -> tuple[float, float, tuple[float, float] | None] | None:
    """The bob's silhouette centre (:func:`silhouette_centre`) in a window around ``(x, y)`` of a frame.

    The window (the bob's size, plus its motion ``speed`` px/frame) is reduced (block
    average) so that the bob is about :data:`SILHOUETTE_DIAMETER` px across: the cost per
    frame does not grow with the resolution. A bob cut by the frame's edge is centred from
    its far outline and ``extent`` (the whole silhouette's half extents, px, from recent
    frames). Returns ``(x, y, half_extent)`` (``half_extent`` in px, ``None`` if the
    silhouette is cut), or ``None`` if the silhouette is not the bob's size (merged with a
    dark object, or lost) or runs out of the window.
    """
    h, w = luma.shape
    g = max(1, int(size // SILHOUETTE_DIAMETER))
    half = 0.8 * size + 0.5 * speed + 3.0 * g
    x0, x1 = _span(x, half, w, g)
    y0, y1 = _span(y, half, h, g)
    if x1 - x0 < 5 * g or y1 - y0 < 5 * g:
        return None
    cut = (x0 == 0, x1 == w, y0 == 0, y1 == h)
    scaled = None if extent is None else (extent[0] / g, extent[1] / g)
    if g == 1 and luma.flags.c_contiguous and (luma.dtype == np.uint8 or luma.dtype == np.float32):
        c = _centre(luma, y0, y1, x0, x1, dark, 5, cut, scaled, 5)  # the window read in place
    else:
        win = luma[y0:y1, x0:x1]
        if g > 1:
            win = cv2.resize(win, ((x1 - x0) // g, (y1 - y0) // g), interpolation=cv2.INTER_AREA)
        # uint8 as it is (the kernel takes its values as float32), anything else as float32
        win = np.ascontiguousarray(win, np.uint8 if win.dtype == np.uint8 else np.float32)
        c = _centre(win, 0, win.shape[0], 0, win.shape[1], dark, 5, cut, scaled, 5 if g == 1 else 3)
    if c is None:
        return None
    cx, cy, area, (left, right, top, bottom), half_extent = c
    expect = 0.25 * math.pi * size * size
    if not 0.4 * expect <= area * g * g <= 2.5 * expect + size * speed:
        return None
    if (left and not cut[0]) or (right and not cut[1]) or (top and not cut[2]) or (bottom and not cut[3]):
        return None  # the silhouette runs out of the window: not the bob alone
    if left or right or top or bottom:
        if extent is None:
            return None
        whole = None
    else:
        whole = (half_extent[0] * g, half_extent[1] * g)
    return x0 + g * cx + 0.5 * (g - 1), y0 + g * cy + 0.5 * (g - 1), whole


def jitter(x: np.ndarray, y: np.ndarray) -> float:
    """Frame-to-frame noise of a track (px): the mean absolute third difference, over √20.

    A smooth swing has small third differences; a localisation that jumps (a template
    sliding along a smeared bob) has large ones.
    """
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 8:
        return float("inf")
    d = np.hypot(np.diff(x[ok], 3), np.diff(y[ok], 3))
    return float(np.mean(d)) / math.sqrt(20.0)
