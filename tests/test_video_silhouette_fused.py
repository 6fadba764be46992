"""The fused silhouette kernel (:func:`tbexp.sources.video._silhouette.silhouette`) against the OpenCV path it replaced.

The reference is :func:`~tbexp.sources.video.locate.silhouette_centre` and
:func:`~tbexp.sources.video.locate.silhouette_near` as they were before the fused kernel
(tbexp 2c90607), on the package's plain reference :func:`tbexp.sources.video._reference.silhouette`
(NumPy around ``cv2.floodFill``, ``cv2.morphologyEx``, ``cv2.dilate``, ``cv2.erode``, and
``cv2.resize`` here).
The fused kernel must give the same silhouette (1e-6 px) on hundreds of random windows of the
kinds the tracker sees, and its binary steps the same pixels as OpenCV's.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import pytest

from tbexp.sources.video import _reference as R
from tbexp.sources.video._silhouette import _bright_range as bright_range
from tbexp.sources.video._silhouette import flood_flat, frame, morph_flat
from tbexp.sources.video.locate import _span, silhouette_centre, silhouette_near

_DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
_SQUARE3 = np.ones((3, 3), np.uint8)


def reference_centre(window, *, dark=True, open_px=5, cut=(False, False, False, False), half_extent=None, ring_px=5):
    """``(x, y, area, clipped, half_extent)`` by the former silhouette_centre (the package's plain reference), or ``None``."""
    win = np.ascontiguousarray(window, np.float32)
    h, w = win.shape
    el = _DISC5 if open_px == 5 else (cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px)) if open_px > 1
                                      else np.ones((1, 1), np.uint8))
    found, x, y, s, bx0, bx1, by0, by1, ex, ey = R.silhouette(win, 0, h, 0, w, dark, False, el,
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


def reference_near(luma, x, y, size, speed, dark, extent):
    """The former silhouette_near (on :func:`reference_centre`)."""
    h, w = luma.shape
    g = max(1, int(size // 48.0))
    half = 0.8 * size + 0.5 * speed + 3.0 * g
    x0, x1 = _span(x, half, w, g)
    y0, y1 = _span(y, half, h, g)
    if x1 - x0 < 5 * g or y1 - y0 < 5 * g:
        return None
    cut = (x0 == 0, x1 == w, y0 == 0, y1 == h)
    win = luma[y0:y1, x0:x1]
    if g > 1:
        win = cv2.resize(win, ((x1 - x0) // g, (y1 - y0) // g), interpolation=cv2.INTER_AREA)
    c = reference_centre(win.astype(np.float32), dark=dark, cut=cut,
                         half_extent=None if extent is None else (extent[0] / g, extent[1] / g),
                         ring_px=5 if g == 1 else 3)
    expect = 0.25 * math.pi * size * size
    if c is None or not 0.4 * expect <= c[2] * g * g <= 2.5 * expect + size * speed:
        return None
    if any(cl and not cu for cl, cu in zip(c[3], cut, strict=True)):
        return None
    if any(c[3]) and extent is None:
        return None
    whole = None if any(c[3]) else (c[4][0] * g, c[4][1] * g)
    return x0 + g * c[0] + 0.5 * (g - 1), y0 + g * c[1] + 0.5 * (g - 1), whole


def scene(rng, h, w, cx, cy, r, *, dark=True):
    """A frame (float, 0…255) of a bob of radius ``r`` at ``(cx, cy)``: blurred, with a string, a highlight, noise, texture, clutter."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    wall = rng.uniform(150, 230)
    img = np.full((h, w), wall)
    kind = rng.integers(0, 3)
    if kind == 1:  # a textured wall
        img += rng.uniform(5, 25) * np.sin(xx / rng.uniform(2, 9) + rng.uniform(0, 6)) * np.cos(yy / rng.uniform(2, 9))
    elif kind == 2:  # blotchy texture (smoothed noise)
        img += cv2.GaussianBlur(rng.normal(0, rng.uniform(10, 40), (h, w)), (0, 0), rng.uniform(1, 4))
    ang, blur = rng.uniform(0, np.pi), rng.uniform(0, 1.2 * r) * (rng.random() < 0.6)
    u, v = (xx - cx) * np.cos(ang) + (yy - cy) * np.sin(ang), -(xx - cx) * np.sin(ang) + (yy - cy) * np.cos(ang)
    d = np.hypot(np.maximum(np.abs(u) - blur, 0.0), v)  # a smear along the motion
    depth = rng.uniform(60, 160)
    img -= depth * np.clip(r + 0.5 - d, 0, 1)
    if rng.random() < 0.4:  # a highlight: a hole in the silhouette
        hx, hy, hr = cx + rng.uniform(-0.5, 0.5) * r, cy + rng.uniform(-0.5, 0.5) * r, rng.uniform(1, max(1.5, 0.35 * r))
        img[(xx - hx) ** 2 + (yy - hy) ** 2 < hr * hr] = wall + 20
    if rng.random() < 0.4:  # the string, one to three px wide, to the top
        sx, t = int(cx + rng.uniform(-2, 2)), int(rng.integers(1, 4))
        img[: max(1, int(cy)), max(0, sx - t // 2) : sx + t - t // 2] = wall - depth * rng.uniform(0.4, 1.2)
    if rng.random() < 0.2:  # another dark object
        ox, oy = rng.uniform(0, w), rng.uniform(0, h)
        img[(xx - ox) ** 2 + (yy - oy) ** 2 < rng.uniform(2, max(3.0, 0.5 * r)) ** 2] = wall - depth
    if rng.random() < 0.15:  # a faint shadow beside the bob
        img -= 0.3 * depth * np.clip(r - np.hypot(xx - cx - 0.6 * r, yy - cy - 0.4 * r), 0, 1)
    img += rng.normal(0, rng.choice([0.5, 3.0, 8.0]), (h, w))  # sensor noise
    if not dark:
        img = 255.0 - img
    return np.clip(img, 0, 255)


@functools.lru_cache(maxsize=1)
def _windows():
    """400 float32 windows: the bob roughly centred, or off centre and cut at one or two sides."""
    rng = np.random.default_rng(2026)
    out = []
    for k in range(400):
        h, w = int(rng.integers(24, 140)), int(rng.integers(24, 140))
        r = rng.uniform(0.12, 0.32) * min(h, w)
        side = k % 6  # 0, 1: centred; 2…5: cut at the left, right, top, bottom
        cx, cy = w / 2 + rng.uniform(-3, 3), h / 2 + rng.uniform(-3, 3)
        off = rng.uniform(0.3, 1.0) * r
        cx, cy = {2: (off, cy), 3: (w - 1 - off, cy), 4: (cx, off), 5: (cx, h - 1 - off)}.get(side, (cx, cy))
        dark = bool(k % 5)
        out.append((scene(rng, h, w, cx, cy, r, dark=dark).astype(np.float32), dark, side))
    out.append((np.full((30, 30), 100, np.float32), True, 0))  # no contrast
    return out


def _assert_same(got, ref):
    assert (got is None) == (ref is None)
    if ref is None:
        return
    x, y, s, clipped, extent = ref
    assert (got.x, got.y) == pytest.approx((x, y), abs=1e-6)
    assert got.area == pytest.approx(s, rel=1e-9)
    assert got.clipped == clipped
    assert got.half_extent == pytest.approx(extent, abs=1e-6)


@pytest.mark.parametrize("ring_px", [5, 3])
def test_fused_silhouette_centre_matches_the_opencv_path(ring_px):
    found = 0
    for win, dark, side in _windows():
        cut = tuple(side == s for s in (2, 3, 4, 5))
        for half_extent in (None, (0.25 * win.shape[1], 0.25 * win.shape[0])):
            ref = reference_centre(win, dark=dark, cut=cut, half_extent=half_extent, ring_px=ring_px)
            _assert_same(silhouette_centre(win, dark=dark, cut=cut, half_extent=half_extent, ring_px=ring_px), ref)
            found += ref is not None
    assert found > 600  # the cases are silhouettes, not mostly empty windows


@pytest.mark.parametrize("open_px", [0, 1, 3, 4, 6, 7])
def test_fused_silhouette_centre_matches_the_opencv_path_for_other_openings(open_px):
    for win, dark, _ in _windows()[:80]:
        _assert_same(silhouette_centre(win, dark=dark, open_px=open_px), reference_centre(win, dark=dark, open_px=open_px))


def test_fused_silhouette_near_matches_the_opencv_path_on_frames():
    rng = np.random.default_rng(17)
    found = 0
    for k in range(300):
        size = float(rng.choice([30.0, 60.0, 102.5, 150.0, 200.0]))
        h, w = int(rng.integers(int(2 * size), int(4 * size))), int(rng.integers(int(2 * size), int(5 * size)))
        side = k % 5  # 0: inside; 1…4: near the left, right, top, bottom edge
        cx, cy = rng.uniform(size, w - size), rng.uniform(size, h - size)
        edge = rng.uniform(-0.3, 0.6) * size
        cx, cy = {1: (edge, cy), 2: (w - 1 - edge, cy), 3: (cx, edge), 4: (cx, h - 1 - edge)}.get(side, (cx, cy))
        dark = bool(k % 4)
        luma = np.rint(scene(rng, h, w, cx, cy, 0.5 * size, dark=dark)).astype(np.uint8)
        speed = float(rng.choice([0.0, 2.0, 15.0]))
        px, py = cx + rng.uniform(-4, 4), cy + rng.uniform(-4, 4)
        for extent in (None, (0.5 * size, 0.5 * size)):
            ref = reference_near(luma, px, py, size, speed, dark, extent)
            got = silhouette_near(luma, px, py, size, speed, dark, extent)
            assert (got is None) == (ref is None)
            if ref is not None:
                found += 1
                assert got[:2] == pytest.approx(ref[:2], abs=1e-6)
                assert (got[2] is None) == (ref[2] is None)
                if ref[2] is not None:
                    assert got[2] == pytest.approx(ref[2], abs=1e-6)
    assert found > 200


def test_fused_silhouette_near_of_a_float_frame_matches_the_opencv_path():
    rng = np.random.default_rng(3)
    for _ in range(20):
        luma = scene(rng, 240, 320, rng.uniform(60, 260), rng.uniform(60, 180), 30.0).astype(np.float32)
        ref = reference_near(luma, 160.0, 120.0, 60.0, 0.0, True, None)
        got = silhouette_near(luma, 160.0, 120.0, 60.0, 0.0, True, None)
        assert (got is None) == (ref is None)
        if ref is not None:
            assert got[:2] == pytest.approx(ref[:2], abs=1e-6)


def _embed(img, r, value, sentinel):
    """``img`` in the kernel's flat layout: margin ``r`` of ``value``, its outermost ring ``sentinel``."""
    h, w = img.shape
    flat = np.empty((h + 2 * r) * (w + 2 * r), np.uint8)
    frame(flat, h, w, r, value, sentinel)
    flat.reshape(h + 2 * r, w + 2 * r)[r : r + h, r : r + w] = img
    return flat


def _extract(flat, h, w, r):
    return flat.reshape(h + 2 * r, w + 2 * r)[r : r + h, r : r + w].copy()


def morph(img, el, erode):
    """:func:`morph_flat` of a 2-D image."""
    h, w = img.shape
    r = max(el.shape) // 2 + 1
    fill = 1 if erode else 0
    out = np.empty((h + 2 * r) * (w + 2 * r), np.uint8)
    morph_flat(_embed(img, r, fill, fill), out, h, r, w + 2 * r, el, erode)
    return _extract(out, h, w, r)


def flood(img, x, y, conn8, new):
    """:func:`flood_flat` of a 2-D image from ``(x, y)`` (the margin and sentinel unlike the seed)."""
    h, w = img.shape
    other = int(img[y, x]) ^ 1
    flat = _embed(img, 1, other, other)
    flood_flat(flat, (y + 1) * (w + 2) + x + 1, w + 2, conn8, new)
    img[:] = _extract(flat, h, w, 1)


_ELEMENTS = [cv2.getStructuringElement(shape, (k, k)) for shape in (cv2.MORPH_ELLIPSE, cv2.MORPH_RECT, cv2.MORPH_CROSS)
             for k in (1, 2, 3, 4, 5, 6, 7)] + [np.array([[0, 1, 1], [1, 1, 0]], np.uint8)]  # an asymmetric one


@pytest.mark.parametrize("el", range(len(_ELEMENTS)))
def test_morph_gives_the_pixels_of_cv2_erode_and_dilate(el):
    rng = np.random.default_rng(el)
    kernel = _ELEMENTS[el]
    for _ in range(20):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        img = (rng.random((h, w)) < rng.uniform(0.2, 0.9)).astype(np.uint8)
        np.testing.assert_array_equal(morph(img, kernel, True), cv2.erode(img, kernel))
        np.testing.assert_array_equal(morph(img, kernel, False), cv2.dilate(img, kernel))
        np.testing.assert_array_equal(morph(morph(img, kernel, True), kernel, False),
                                      cv2.morphologyEx(img, cv2.MORPH_OPEN, kernel))
    if kernel.shape == (3, 3) and kernel.all():
        np.testing.assert_array_equal(morph(img, kernel, True), cv2.erode(img, kernel, borderType=cv2.BORDER_REPLICATE))


@pytest.mark.parametrize("conn8", [False, True])
def test_flood_fills_the_pixels_of_cv2_floodfill(conn8):
    rng = np.random.default_rng(int(conn8))
    for _ in range(200):
        h, w = (int(v) for v in rng.integers(1, 60, 2))
        img = (rng.random((h, w)) < rng.uniform(0.3, 0.8)).astype(np.uint8)
        if rng.random() < 0.5:  # blobs and spirals rather than salt
            img = (cv2.GaussianBlur(img.astype(np.float32), (0, 0), 2.0) > 0.5).astype(np.uint8)
        y, x = int(rng.integers(0, h)), int(rng.integers(0, w))
        ref = img.copy()
        cv2.floodFill(ref, None, (x, y), 2, 0, 0, 8 if conn8 else 4)
        got = img.copy()
        flood(got, x, y, conn8, 2)
        np.testing.assert_array_equal(got, ref)


def test_fused_silhouette_centre_takes_the_first_of_two_equally_near_components():
    yy, xx = np.mgrid[0:61, 0:61]
    img = np.full((61, 61), 200.0, np.float32)
    for cx in (14, 46):  # the window's centre (30, 30) between two bobs, 8 px from each
        img[(xx - cx) ** 2 + (yy - 30) ** 2 <= 64] = 40.0
    got, ref = silhouette_centre(img), reference_centre(img)
    assert got.x == pytest.approx(14.0, abs=1e-6) and got.x == pytest.approx(ref[0], abs=1e-6)


@pytest.mark.parametrize("dark", [True, False])
def test_bright_range_gives_the_float_thresholds_pixels(dark):
    rng = np.random.default_rng(5 + dark)
    values = np.arange(256, dtype=np.float32)
    for _ in range(2000):
        a, b = sorted(rng.uniform(0, 255, 2))
        if b - a <= 4:
            continue
        hi, lo = (np.float32(b), np.float32(a)) if dark else (np.float32(a), np.float32(b))
        if rng.random() < 0.5:  # integer levels, as from a uint8 histogram
            hi, lo = np.float32(np.rint(hi)), np.float32(np.rint(lo))
        scale = np.float32(1.0 / (np.float64(hi) - np.float64(lo)))
        va, vb = bright_range(hi, scale)
        expect = (hi - values) * scale <= np.float32(0.5)
        np.testing.assert_array_equal((values >= va) & (values <= vb), expect)
