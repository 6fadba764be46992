"""The detection look's fused passes (``tbexp.sources.video._motion``) against the numpy/OpenCV expressions they replace.

The look (``method="auto"``'s detection) reduces its frames into uint16 block sums and a
factor per frame, takes their per-pixel median, the noise of the differences from it, the
moving pixels' boxes and their opening in numba kernels. Each is checked here against the
plain computation it stands for (``normalise_brightness(reduce_block(...))``, ``np.sort``,
``np.median``, ``np.percentile``, ``cv2.morphologyEx``, ``cv2.boundingRect``) on random
and rendered frames. The kernels do the same float32 arithmetic in the same order, so the
results are equal, not merely close.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from tbexp.sources.video import _motion as M
from tbexp.sources.video import _reference as R
from tbexp.sources.video._blobs import DISC3, percentile
from tbexp.sources.video.detect import LookFrames, detect_bob, normalise_brightness
from tbexp.sources.video.match import reduce_block


def _frames(rng, n, shape, levels=256):
    """Luma frames: a smooth background, a bright disc moving across it, noise, a flicker of the exposure."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w]
    bg = 60 + 40 * np.sin(xx / 17.0) * np.cos(yy / 23.0)
    out = []
    for k in range(n):
        cx, cy = w * (0.2 + 0.6 * k / max(1, n - 1)), h * (0.5 + 0.2 * np.sin(k / 3))
        img = bg + 120 * (np.hypot(xx - cx, yy - cy) < 0.08 * min(h, w)) + rng.normal(0, 2, (h, w))
        img *= 1 + 0.05 * np.sin(k)
        out.append(np.clip(np.round(img) * (255 // (levels - 1)), 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize("factor", [1, 2, 3, 4, 5])
def test_fused_reduction_equals_reduce_block_then_normalise_brightness(factor):
    rng = np.random.default_rng(factor)
    frames = _frames(rng, 5, (97 * factor + factor - 1, 131 * factor + 1))
    look = LookFrames(factor, len(frames))
    for f in frames:
        look.add(f)
    old = np.stack([normalise_brightness(reduce_block(f, factor)) for f in frames])
    np.testing.assert_array_equal(look.frames, old)  # the float path's values, to the bit
    assert look.value_range == (float(old.min()), float(old.max()))
    np.testing.assert_array_equal(look[3], old[3])
    np.testing.assert_array_equal(look.crop(2, 10, 40, 5, 77), old[2, 10:40, 5:77])


@pytest.mark.parametrize("factor", [1, 2, 3, 4, 5])
def test_block_sums_and_scale_equal_the_reference(factor):
    rng = np.random.default_rng(10 + factor)
    for f in _frames(rng, 3, (97 * factor + factor - 1, 131 * factor + 1)):
        h, w = f.shape[0] // factor, f.shape[1] // factor
        got, want = np.empty((h, w), np.uint16), np.empty((h, w), np.uint16)
        a = M.reduce_sums_into(f, factor, got)
        b = R.reduce_sums_into(f, factor, want)
        np.testing.assert_array_equal(got, want)
        assert (float(a[0]), int(a[1]), int(a[2])) == (float(b[0]), int(b[1]), int(b[2]))
        np.testing.assert_array_equal(want, f[: h * factor, : w * factor].reshape(h, factor, w, factor).sum(axis=(1, 3)))


def test_fused_reduction_is_within_half_a_level_of_the_float_path_on_a_dark_clip():
    """A dark frame (median near 1): the normalisation's factor is largest there, the rounding still far below the 6-level threshold."""
    rng = np.random.default_rng(7)
    f = rng.integers(0, 4, (360, 640)).astype(np.uint8)
    look = LookFrames(2, 1)
    look.add(f)
    old = normalise_brightness(reduce_block(f, 2))
    assert float(np.abs(look.frames[0] - old).max()) <= 0.5


def test_float_frames_are_taken_as_they_are():
    frames = [np.random.default_rng(i).random((20, 30)).astype(np.float32) * 200 for i in range(4)]
    look = LookFrames.of(frames)
    np.testing.assert_array_equal(look.frames, np.stack(frames))
    assert look.value_range == (float(np.min(frames)), float(np.max(frames)))


@pytest.mark.parametrize("n", list(range(1, 13)))
def test_sorting_network_sorts_every_zero_one_sequence(n):
    """The 0-1 principle: a compare-exchange network that sorts all 2**n sequences of 0 and 1 sorts everything."""
    pairs = M.sorting_network(n)
    seqs = np.array(list(itertools.product([0, 1], repeat=n)), np.int8)
    for i, j in pairs:
        lo, hi = np.minimum(seqs[:, i], seqs[:, j]), np.maximum(seqs[:, i], seqs[:, j])
        seqs[:, i], seqs[:, j] = lo, hi
    assert (np.diff(seqs, axis=1) >= 0).all()


@pytest.mark.parametrize("n_frames", [1, 2, 3, 16, 17, 33, 48, 52])
def test_median_background_and_noise_equal_numpy(n_frames):
    rng = np.random.default_rng(n_frames)
    stack = (np.round(rng.random((n_frames, 23, 41)) * 40) * np.float32(1.3)).astype(np.float32)
    step = max(1, n_frames // 16)
    pairs = M.sorting_network(len(range(0, n_frames, step)))
    want = np.empty(stack.shape[1:], np.float32)
    want_noise = R.median_background(stack, np.float32(1), np.ones(n_frames, np.float32), step, pairs, want)
    np.testing.assert_array_equal(want, np.median(stack[::step], axis=0))  # the reference is numpy's median
    bg = np.empty(stack.shape[1:], np.float32)
    noise = M.median_background(stack, np.float32(1), np.ones(n_frames, np.float32), step, pairs, bg)
    np.testing.assert_array_equal(bg, want)
    assert np.sort(noise).tolist() == np.sort(want_noise).tolist()
    assert M.sample_median(noise) == R.sample_median(want_noise) == np.median(np.abs(stack - bg[None])[::step, ::3, ::3])


@pytest.mark.parametrize("seed", range(6))
def test_sample_median_equals_numpy_median(seed):
    rng = np.random.default_rng(seed)
    v = (rng.random(int(rng.integers(1, 5000))) * rng.choice([1, 10, 1000])).astype(np.float32)
    if seed % 2:
        v = np.round(v)  # many ties
    assert M.sample_median(v) == R.sample_median(v) == np.median(v)
    t = np.float32(np.median(v))
    assert M.count_at_most(v, t) == R.count_at_most(v, t) == np.count_nonzero(v <= t)


def test_percentile_equals_numpy_percentile():
    rng = np.random.default_rng(0)
    for _ in range(500):
        v = (rng.random(int(rng.integers(8, 3000))) * 100).astype(np.float32)
        if rng.random() < 0.5:
            v = np.round(v)
        # numpy's percentile of the values as float64 (its rounding for float32 data differs by release)
        assert percentile(v, 95) == np.percentile(v.astype(np.float64), 95)


def test_motion_boxes_equal_the_thresholded_differences():
    rng = np.random.default_rng(3)
    look = LookFrames(2, 6)
    for f in _frames(rng, 6, (120, 200)):
        look.add(f)
    stack = look.frames
    bg = np.median(stack, axis=0).astype(np.float32)
    thr = np.float32(9.0)
    counts, boxes = np.empty(6, np.int64), np.empty((6, 4), np.int64)
    M.motion_boxes(look.stack, look.inv, look.scales, bg, thr, counts, boxes)
    want_counts, want_boxes = np.empty(6, np.int64), np.empty((6, 4), np.int64)
    R.motion_boxes(look.stack, look.inv, look.scales, bg, thr, want_counts, want_boxes)
    np.testing.assert_array_equal(counts, want_counts)
    np.testing.assert_array_equal(boxes, want_boxes)
    for i in range(6):  # the reference is the thresholded difference's count and bounding box
        m = (np.abs(stack[i] - bg) > thr).view(np.uint8)
        assert want_counts[i] == np.count_nonzero(m)
        x, y, w, h = cv2.boundingRect(m)
        assert tuple(want_boxes[i]) == ((x, y, x + w, y + h) if w else (0, 0, 0, 0))
    assert want_counts.min() > 0


def test_opened_motion_equals_opencvs_opening_of_the_whole_mask():
    rng = np.random.default_rng(1)
    for _ in range(400):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        frame = rng.random((h, w)).astype(np.float32)
        bg = np.zeros((h, w), np.float32)
        thr = np.float32(rng.choice([0.1, 0.4, 0.7]))
        full = (np.abs(frame - bg) > thr).view(np.uint8)
        ys, xs = np.nonzero(full)
        if not len(ys):
            continue
        want = cv2.morphologyEx(full, cv2.MORPH_OPEN, DISC3)  # OpenCV's default border
        x0, y0 = max(0, xs.min() - 1), max(0, ys.min() - 1)
        x1, y1 = min(w, xs.max() + 2), min(h, ys.max() + 2)
        m, bx, by, bw, bh = M.opened_motion(frame, np.float32(1), np.float32(1), bg, thr, x0, y0, x1, y1)
        rm, *rbox = R.opened_motion(frame, np.float32(1), np.float32(1), bg, thr, x0, y0, x1, y1)
        np.testing.assert_array_equal(m, rm)
        assert [bx, by, bw, bh] == rbox
        got = np.zeros((h, w), np.uint8)
        got[y0:y1, x0:x1] = m
        np.testing.assert_array_equal(got, want)
        wx, wy, ww, wh = cv2.boundingRect(want)
        assert (bw == 0) == (ww == 0)
        if ww:
            assert (bx + x0, by + y0, bw, bh) == (wx, wy, ww, wh)


def test_rescale_to_uint8_equals_clip_and_truncate():
    rng = np.random.default_rng(2)
    f = (rng.random((57, 91)) * 320 - 20).astype(np.float32)
    want = np.clip((f - 3.5) * (255 / 290.0), 0, 255).astype(np.uint8)
    np.testing.assert_array_equal(M.rescale_to_uint8(f, 3.5, 255 / 290.0), want)
    np.testing.assert_array_equal(R.rescale_to_uint8(f, 3.5, 255 / 290.0), want)


def test_detection_of_the_look_equals_that_of_its_float_frames():
    rng = np.random.default_rng(5)
    luma = _frames(rng, 24, (270, 480))
    look = LookFrames(2, len(luma))
    for f in luma:
        look.add(f)
    idx = list(range(len(luma)))
    a = detect_bob(look, idx, 2, path="clip")
    b = detect_bob([normalise_brightness(reduce_block(f, 2)) for f in luma], idx, 2, path="clip")
    assert (a.frame, a.x, a.y, a.size, a.positions) == (b.frame, b.x, b.y, b.size, b.positions)
    np.testing.assert_array_equal(a.background, b.background)
    assert abs(a.size - 2 * 0.08 * 270) < 3  # the disc's diameter (px, full resolution)


def test_a_frame_of_another_size_is_refused():
    look = LookFrames(2, 3)
    look.add(np.zeros((40, 60), np.uint8))
    with pytest.raises(ValueError, match="change size"):
        look.add(np.zeros((38, 60), np.uint8))
