"""The compiled silhouette kernel (:mod:`tbexp.sources.video._silhouette`) against the NumPy/OpenCV reference.

The reference is the implementation of :func:`~tbexp.sources.video.locate.silhouette_centre`
before the kernel (small NumPy/OpenCV calls: ``np.partition``, ``cv2.floodFill``,
``cv2.morphologyEx``, ``cv2.dilate``/``erode``, ``cv2.boundingRect``); the kernel must give the
same silhouette to 1e-4 px on windows of the kinds the tracker sees.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np
import pytest

from tbexp.sources.video.locate import fill_holes, silhouette_centre

_DISC5 = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
_SQUARE3 = np.ones((3, 3), np.uint8)


def _longest(mass):
    if mass.size < 3:
        return float(mass.max())
    m = np.sort(mass)
    return (float(m[-1]) + float(m[-2]) + float(m[-3])) / 3.0


def reference(window, *, dark=True, open_px=5, ring_px=5):
    """``(x, y, area, clipped, half_extent)`` by the former NumPy/OpenCV code, or ``None``."""
    win = np.asarray(window, np.float32)
    flat = (win[::3, ::3] if win.size > 2500 else win).ravel()  # the levels from a ninth of a large window
    k_lo, k_hi = int(0.03 * (flat.size - 1)), int(0.8 * (flat.size - 1))
    if not dark:  # a bright bob: the same with the levels mirrored
        k_lo, k_hi = flat.size - 1 - k_lo, flat.size - 1 - k_hi
    part = np.partition(flat, (min(k_lo, k_hi), max(k_lo, k_hi)))
    hi, lo = float(part[k_hi]), float(part[k_lo])
    if not abs(hi - lo) > 4.0:
        return None
    soft = (hi - win) * np.float32(1.0 / (hi - lo))
    np.clip(soft, 0.0, 1.0, out=soft)
    dark_px = soft > 0.5
    # holes filled (a highlight, also one near the outline)
    core = fill_holes(dark_px)
    if open_px > 1:
        disc = _DISC5 if open_px == 5 else cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px))
        core = cv2.morphologyEx(core, cv2.MORPH_OPEN, disc)
    h, w = win.shape
    cy, cx = h // 2, w // 2
    # the component nearest to the window's centre: that of the silhouette pixel nearest to it
    if not core[cy, cx]:
        ys, xs = np.nonzero(core)
        if not ys.size:
            return None
        i = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
        cy, cx = int(ys[i]), int(xs[i])
    flood = np.zeros((h + 2, w + 2), np.uint8)
    cv2.floodFill(core, flood, (cx, cy), 1, 0, 0, 8 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
    filled = flood[1:-1, 1:-1]
    inside = filled.view(bool)
    ring = cv2.dilate(filled, _DISC5 if ring_px >= 5 else _SQUARE3).view(bool)
    # the outline's partial pixels count by their darkness; pixels darker than half-way outside
    # the silhouette (a string cut off by the opening) do not count; the inside counts whole
    full = soft * (ring & ~(dark_px & ~inside))
    np.maximum(full, cv2.erode(filled, _SQUARE3, borderType=cv2.BORDER_REPLICATE), out=full)
    bx, by, bw, bh = cv2.boundingRect(filled)
    clipped = (bx == 0, bx + bw == w, by == 0, by + bh == h)
    col, row = full.sum(axis=0), full.sum(axis=1)
    s = float(col.sum())
    x, y = float(col @ np.arange(w, dtype=np.float32)) / s, float(row @ np.arange(h, dtype=np.float32)) / s
    extent = (0.5 * _longest(row), 0.5 * _longest(col))
    return x, y, s, clipped, extent


@functools.lru_cache(maxsize=1)
def _windows():
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:90, 0:90].astype(np.float32)
    out = []
    for k in range(60):
        cx, cy, r = 45 + rng.uniform(-12, 12), 45 + rng.uniform(-12, 12), rng.uniform(10, 26)
        blur = rng.uniform(0, 12)  # a smear along x
        d = np.hypot(np.maximum(np.abs(xx - cx) - blur, 0), yy - cy)
        img = 200 - 140 * np.clip(r + 0.5 - d, 0, 1)  # anti-aliased disc
        img += rng.normal(0, 2 + 6 * (k % 3), img.shape)  # sensor noise, texture
        if k % 4 == 0:  # a highlight (a hole in the silhouette)
            img[(xx - cx + 4) ** 2 + (yy - cy + 4) ** 2 < 9] = 255
        if k % 5 == 0:  # a string
            img[: int(cy), int(cx)] = 30
        if k % 6 == 0:  # a second dark object at the edge
            img[:, :6] = 40
        size = (90, 90) if k % 7 else (40, 61)  # also a small window (no subsampling of the levels)
        win = img[: size[0], : size[1]].astype(np.float32)
        out.append((win, True) if k % 8 else (np.float32(255) - win, False))  # also a bright bob
    out.append((np.full((30, 30), 100, np.float32), True))  # no contrast
    return out


@pytest.mark.parametrize("case", range(61))
@pytest.mark.parametrize("ring_px", [5, 3])
def test_silhouette_kernel_matches_reference(case, ring_px):
    win, dark = _windows()[case]
    ref = reference(win, dark=dark, ring_px=ring_px)
    got = silhouette_centre(win, dark=dark, ring_px=ring_px)
    if ref is None:
        assert got is None
        return
    x, y, s, clipped, extent = ref
    assert got is not None
    assert got.x == pytest.approx(x, abs=1e-4) and got.y == pytest.approx(y, abs=1e-4)
    assert got.area == pytest.approx(s, rel=1e-5)
    assert got.clipped == clipped
    assert got.half_extent == pytest.approx(extent, rel=1e-5)


@pytest.mark.parametrize("open_px", [0, 3, 7])
def test_silhouette_kernel_matches_reference_for_other_openings(open_px):
    for win, dark in _windows()[:12]:
        ref = reference(win, dark=dark, open_px=open_px)
        got = silhouette_centre(win, dark=dark, open_px=open_px)
        assert (ref is None) == (got is None)
        if ref is not None:
            assert (got.x, got.y) == pytest.approx(ref[:2], abs=1e-4)
            assert got.clipped == ref[3]


def test_silhouette_kernel_accepts_a_strided_window():
    win, dark = _windows()[1]
    big = np.zeros((90, 180), np.float32)
    big[:, ::2] = win
    got, ref = silhouette_centre(big[:, ::2], dark=dark), reference(win, dark=dark)
    assert (got.x, got.y) == pytest.approx(ref[:2], abs=1e-4)


@pytest.mark.parametrize("n", [1, 2, 3, 10, 101, 2704])
def test_select_gives_the_order_statistic_of_numpy_partition(n):
    from tbexp.sources.video._silhouette import select

    rng = np.random.default_rng(n)
    for values in (rng.normal(size=n), rng.integers(0, 4, size=n), np.zeros(n)):
        a = values.astype(np.float32)
        for k in {0, n // 3, n - 1}:
            assert select(a.copy(), k, 0, n - 1) == np.partition(a, k)[k]
