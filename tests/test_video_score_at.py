"""``Matcher.score_at`` (a numba kernel) equals OpenCV's masked ``TM_CCOEFF_NORMED`` at that place."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tbexp.sources.video.match import Matcher


@pytest.mark.parametrize("f", [1, 2, 3])
@pytest.mark.parametrize("masked", [True, False])
def test_score_at_equals_opencv_masked_correlation(f, masked):
    rng = np.random.default_rng(f)
    side = 15
    yy, xx = np.mgrid[0:side, 0:side].astype(np.float32)
    template = (120 + 60 * np.exp(-((xx - 7) ** 2 + (yy - 7) ** 2) / 20) + rng.normal(0, 3, (side, side))).astype(np.float32)
    mask = ((xx - 7) ** 2 + (yy - 7) ** 2 <= 36).astype(np.float32) if masked else None
    luma = rng.integers(0, 256, (60 * f, 80 * f)).astype(np.uint8)
    matcher = Matcher(template, f, luma.shape, mask)
    reduced = cv2.resize(luma, (80, 60), interpolation=cv2.INTER_AREA).astype(np.float32)
    if mask is None:
        res = cv2.matchTemplate(reduced, template, cv2.TM_CCOEFF_NORMED)
    else:
        res = cv2.matchTemplate(reduced, template, cv2.TM_CCOEFF_NORMED, mask=mask)
    for ix, iy in [(0, 0), (10, 20), (80 - side, 60 - side)]:
        cx, cy = (ix + 7) * f + 0.5 * (f - 1), (iy + 7) * f + 0.5 * (f - 1)
        assert matcher.score_at(luma, cx, cy) == pytest.approx(float(res[iy, ix]), abs=2e-4)
    assert matcher.score_at(luma, 2.0 * f, 2.0 * f) is None  # the template would reach past the frame


@pytest.mark.parametrize("f", [1, 3])
@pytest.mark.parametrize("masked", [True, False])
def test_near_climbs_to_the_full_search_match(f, masked):
    """``Matcher.near`` (a hill climb of the one-place correlation) finds the match of ``Matcher.at`` (the whole region)."""
    rng = np.random.default_rng(10 + f)
    side = 15
    yy, xx = np.mgrid[0:side, 0:side].astype(np.float32)
    template = (200 - 120 * np.exp(-((xx - 7) ** 2 + (yy - 7) ** 2) / 20)).astype(np.float32)
    mask = ((xx - 7) ** 2 + (yy - 7) ** 2 <= 36).astype(np.float32) if masked else None
    gy, gx = np.mgrid[0 : 60 * f, 0 : 80 * f].astype(np.float32)
    bob_x, bob_y = 37.3 * f, 28.6 * f
    luma = (200 - 120 * np.exp(-(((gx - bob_x) / f) ** 2 + ((gy - bob_y) / f) ** 2) / 20) + rng.normal(0, 2, gx.shape))
    luma = luma.clip(0, 255).astype(np.uint8)
    matcher = Matcher(template, f, luma.shape, mask)
    for start in [(bob_x, bob_y), (bob_x + 3.0 * f, bob_y - 2.0 * f)]:  # on the bob; a few working px off
        full = matcher.at(luma, *start, 6.0)
        near = matcher.near(luma, *start, 6.0)
        assert near[0] == pytest.approx(full[0], abs=1e-3) and near[1] == pytest.approx(full[1], abs=1e-3)
        assert near[2] == pytest.approx(full[2], abs=2e-4) and near[3] == full[3]
        assert near[0] == pytest.approx(bob_x, abs=0.2 * f) and near[1] == pytest.approx(bob_y, abs=0.2 * f)


def test_near_reports_a_peak_on_the_region_border():
    """A bob beyond the reach: the climb stops on the region's border and says so (the tracker then widens the search)."""
    side = 15
    yy, xx = np.mgrid[0:side, 0:side].astype(np.float32)
    template = (200 - 120 * np.exp(-((xx - 7) ** 2 + (yy - 7) ** 2) / 20)).astype(np.float32)
    gy, gx = np.mgrid[0:80, 0:100].astype(np.float32)
    luma = (200 - 120 * np.exp(-((gx - 60.0) ** 2 + (gy - 40.0) ** 2) / 20)).astype(np.uint8)
    matcher = Matcher(template, 1, luma.shape)
    near, full = matcher.near(luma, 40.0, 40.0, 4.0), matcher.at(luma, 40.0, 40.0, 4.0)
    assert near[3] and full[3]
    assert near[0] == pytest.approx(full[0], abs=1e-3)


@pytest.mark.parametrize("masked", [True, False])
def test_correlation_kernels_equal_the_packages_reference(masked):
    from tbexp.sources.video import _match_kernels as K
    from tbexp.sources.video import _reference as R

    rng = np.random.default_rng(8)
    t = (rng.random((17, 13)) * 200).astype(np.float32)
    msk = (rng.random((17, 13)) > 0.4).astype(np.float32) if masked else np.zeros((0, 0), np.float32)
    terms, want_terms = K.kernel_terms(t, msk), R.kernel_terms(t, msk)
    for got, want in zip(terms, want_terms, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-9)
    a, m, m2, sm, sm2, sa, sat = want_terms
    roi = (rng.random((60, 70)) * 255).astype(np.float32)
    roi[20:37, 30:43] = t + rng.normal(0, 2, t.shape)  # the template, noisy, at (20, 30)
    for y0, x0 in [(0, 0), (20, 30), (60 - 17, 70 - 13), (5, 41)]:
        assert K.correlation_at(roi, y0, x0, 17, 13, a, m, m2, sm, sm2, sa, sat) == pytest.approx(
            R.correlation_at(roi, y0, x0, 17, 13, a, m, m2, sm, sm2, sa, sat), abs=1e-9)
    patch = np.ascontiguousarray(roi[20:37, 30:43])
    assert K.masked_correlation(patch, a, m, m2, sm, sm2, sa, sat) == pytest.approx(
        R.masked_correlation(patch, a, m, m2, sm, sm2, sa, sat), abs=1e-9)
    res_k, res_r = np.empty((60 - 16, 70 - 12)), np.empty((60 - 16, 70 - 12))
    got = K.climb_peak(roi, 0, 0, 17, 13, a, m, m2, sm, sm2, sa, sat, res_k, 19, 29, 20)
    want = R.climb_peak(roi, 0, 0, 17, 13, a, m, m2, sm, sm2, sa, sat, res_r, 19, 29, 20)
    assert got[0] == want[0] is True and got[4] == want[4]
    assert got[1:4] == pytest.approx(want[1:4], abs=1e-9)
    assert want[1:3] == pytest.approx((30 + 6, 20 + 8), abs=0.5)  # one place off: the climb ends on the template's place
