"""The silhouette kernel's run-based binary steps against OpenCV, and its window read in place.

:func:`~tbexp.sources.video._silhouette.fill_holes_flat` (the holes from the gaps between a
row's first and last set pixel) must set the pixels that ``cv2.floodFill`` of the zeros from
the border does not reach, :func:`~tbexp.sources.video._silhouette.component8` (a union-find
over the rows' runs) the pixels of an 8-connected ``cv2.floodFill`` and their bounding box,
and :func:`~tbexp.sources.video.locate.silhouette_near` the same centre whether it reads the
frame in place or a copy of the window.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tbexp.sources.video._binary import component8, fill_holes_flat, frame, row_extents
from tbexp.sources.video.locate import fill_holes, silhouette_centre, silhouette_near

R = 3  # the kernel's margin


def _flat(img, value=0):
    """``img`` (uint8, 2-D) in the kernel's flat layout, margin :data:`R` of ``value``."""
    h, w = img.shape
    flat = np.empty((h + 2 * R) * (w + 2 * R), np.uint8)
    frame(flat, h, w, R, value, value)
    flat.reshape(h + 2 * R, w + 2 * R)[R : R + h, R : R + w] = img
    return flat


def _image(flat, h, w):
    return flat.reshape(h + 2 * R, w + 2 * R)[R : R + h, R : R + w].copy()


def _masks(seed, count):
    """Random binary images: salt, smoothed blobs, and rings with holes, islands and channels to the border."""
    rng = np.random.default_rng(seed)
    for k in range(count):
        h, w = (int(v) for v in rng.integers(1, 70, 2))
        img = (rng.random((h, w)) < rng.uniform(0.2, 0.9)).astype(np.uint8)
        if k % 3 == 1:
            img = (cv2.GaussianBlur(img.astype(np.float32), (0, 0), rng.uniform(1, 4)) > rng.uniform(0.3, 0.7)).astype(np.uint8)
        elif k % 3 == 2:  # nested rings: a ring, a hole in it, an island in the hole, channels cut through
            yy, xx = np.mgrid[0:h, 0:w]
            d = np.hypot(yy - rng.uniform(0, h), xx - rng.uniform(0, w))
            img = ((d.astype(int) // int(rng.integers(2, 6))) % 2).astype(np.uint8)
            for _ in range(int(rng.integers(0, 3))):
                img[int(rng.integers(0, h)), :] = 0 if rng.random() < 0.5 else img[int(rng.integers(0, h)), :]
                img[:, int(rng.integers(0, w))] = 0
        yield img


def test_fill_holes_flat_sets_the_pixels_a_flood_from_the_border_does_not_reach():
    holes = 0
    for img in _masks(11, 600):
        h, w = img.shape
        flat = _flat(img)
        first, last, count = (np.empty(h, np.int64) for _ in range(3))
        row_extents(flat, h, w, R, first, last, count)
        fill_holes_flat(flat, h, w, R, first, last, count)
        ref = fill_holes(img)
        np.testing.assert_array_equal(_image(flat, h, w), ref)
        holes += int((ref != img).any())
    assert holes > 100  # most cases have holes to fill


def test_row_extents_are_each_rows_first_last_and_count():
    for img in _masks(12, 200):
        h, w = img.shape
        first, last, count = (np.empty(h, np.int64) for _ in range(3))
        row_extents(_flat(img), h, w, R, first, last, count)
        for y in range(h):
            xs = np.flatnonzero(img[y])
            assert (first[y], last[y], count[y]) == ((xs[0], xs[-1], xs.size) if xs.size else (w, -1, 0))


def test_component8_gives_the_pixels_and_the_box_of_an_8_connected_floodfill():
    rng = np.random.default_rng(13)
    for img in _masks(13, 600):
        ys, xs = np.nonzero(img)
        if not ys.size:
            continue
        i = int(rng.integers(0, ys.size))
        h, w = img.shape
        out = np.empty((h + 2 * R) * (w + 2 * R), np.uint8)
        box = component8(_flat(img), h, w, R, int(ys[i]), int(xs[i]), out)
        mask = np.zeros((h + 2, w + 2), np.uint8)
        cv2.floodFill(img.copy(), mask, (int(xs[i]), int(ys[i])), 1, 0, 0, 8 | cv2.FLOODFILL_MASK_ONLY | (1 << 8))
        ref = mask[1:-1, 1:-1]
        np.testing.assert_array_equal(out.reshape(h + 2 * R, w + 2 * R)[R : R + h, R : R + w], ref)
        assert not out.reshape(h + 2 * R, w + 2 * R)[:R].any() and not out.reshape(h + 2 * R, w + 2 * R)[:, :R].any()
        x, y, bw, bh = cv2.boundingRect(ref)
        assert box == (y, y + bh - 1, x, x + bw - 1)


def _frame_with_bob(rng, h, w, cx, cy, radius):
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.full((h, w), rng.uniform(150, 220)) + rng.normal(0, 4, (h, w))
    img[(xx - cx) ** 2 + (yy - cy) ** 2 <= radius * radius] -= rng.uniform(80, 120)
    img[(xx - cx - 0.3 * radius) ** 2 + (yy - cy + 0.3 * radius) ** 2 <= 0.04 * radius * radius] += 90  # a highlight
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("size", [40.0, 61.0])
def test_silhouette_near_reads_the_frame_in_place_as_a_copy_of_the_window(size):
    rng = np.random.default_rng(int(size))
    found = 0
    for _ in range(30):
        cx, cy = rng.uniform(0, 240), rng.uniform(0, 180)  # also cut by the frame's edge
        luma = _frame_with_bob(rng, 180, 240, cx, cy, 0.5 * size)
        x, y = cx + rng.uniform(-4, 4), cy + rng.uniform(-4, 4)
        strided = np.zeros((180, 480), np.uint8)[:, ::2]  # the same pixels, not contiguous: read from a copy
        strided[:] = luma
        for extent in (None, (0.5 * size, 0.5 * size)):
            got, ref = silhouette_near(luma, x, y, size, 0.0, True, extent), silhouette_near(strided, x, y, size, 0.0, True, extent)
            assert got == ref
            found += got is not None
    assert found > 10


def test_silhouette_centre_of_a_view_is_that_of_its_copy():
    rng = np.random.default_rng(7)
    luma = _frame_with_bob(rng, 120, 160, 70.3, 60.8, 20.0).astype(np.float32)
    view = luma[20:100, 30:120]
    got, ref = silhouette_centre(view), silhouette_centre(view.copy())
    assert got == ref and got is not None
