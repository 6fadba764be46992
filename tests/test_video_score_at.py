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
