"""``Matcher.smeared`` (a numba kernel) equals the mean of OpenCV ``warpAffine`` shifts (its former code)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tbexp.sources.video.match import Matcher


def _warp_smear(t: np.ndarray, mask: np.ndarray | None, vx: float, vy: float):
    """The motion-blurred template as the mean of ``warpAffine`` translations (the mask: their maximum)."""
    n = int(math.ceil(math.hypot(vx, vy))) + 1
    acc = np.zeros_like(t)
    macc = None if mask is None else np.zeros_like(mask)
    for s in np.linspace(-0.5, 0.5, n):
        a = np.float32([[1, 0, s * vx], [0, 1, s * vy]])
        acc += cv2.warpAffine(t, a, t.shape[::-1], flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if macc is not None:
            macc = np.maximum(macc, cv2.warpAffine(mask, a, t.shape[::-1], flags=cv2.INTER_LINEAR))
    return acc / np.float32(n), macc


@pytest.mark.parametrize("v", [(3.3, -1.7), (12.4, 5.1), (-0.9, 0.5), (0.0, -7.77), (30.2, 0.1)])
@pytest.mark.parametrize("masked", [True, False])
def test_smeared_template_equals_the_mean_of_warp_affine_shifts(v, masked):
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:45, 0:45]
    t = (120 + 60 * np.exp(-((xx - 22) ** 2 + (yy - 20) ** 2) / 150) + rng.random((45, 45)) * 20).astype(np.float32)
    mask = ((xx - 22) ** 2 + (yy - 22) ** 2 <= 400).astype(np.float32) if masked else None
    got_t, got_m = Matcher(t, 1, (360, 640), mask).smeared(*v)
    want_t, want_m = _warp_smear(t, mask, *v)
    assert np.abs(got_t - want_t).max() < 1e-3  # gray levels, of 200
    if masked:
        assert np.abs(got_m - want_m).max() < 1e-5
    else:
        assert got_m is None


def test_short_motion_leaves_the_template_as_it_is():
    t = np.arange(49, dtype=np.float32).reshape(7, 7)
    m = Matcher(t, 1, (100, 100))
    got, mask = m.smeared(0.5, 0.3)
    assert got is t and mask is None


@pytest.mark.parametrize("v", [(3.3, -1.7), (12.4, 5.1), (-0.9, 0.5), (0.0, -7.77), (30.2, 0.1)])
@pytest.mark.parametrize("masked", [True, False])
def test_smear_kernel_equals_the_packages_reference(v, masked):
    from tbexp.sources.video import _match_kernels as K
    from tbexp.sources.video import _reference as R

    rng = np.random.default_rng(4)
    t = (rng.random((33, 41)) * 200).astype(np.float32)
    matcher = Matcher(t, 1, (360, 640), (rng.random((33, 41)) > 0.3).astype(np.float32) if masked else None)
    tp, mp, pad = matcher._padded(*v)
    sx, sy = K.shifts(*v)
    got, got_m = np.empty_like(t), np.empty_like(t)
    want, want_m = np.empty_like(t), np.empty_like(t)
    K.smear(tp, mp, pad, sx, sy, got, got_m)
    R.smear(tp, mp, pad, sx, sy, want, want_m)
    assert np.abs(got - want).max() < 1e-4  # gray levels: numba's reassociated sums
    np.testing.assert_allclose(got_m, want_m, atol=1e-6)
    assert (want_m.max() > 0.5) == masked
