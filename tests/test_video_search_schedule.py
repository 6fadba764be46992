"""The tracker's cheaper searches give the matches of the full ones.

- a large region (re-detection) is searched coarse to fine (``Matcher._coarse_at``): the same
  match as OpenCV's masked correlation over the whole region at full scale;
- after the blur warm-up one motion-blur length is tried per frame (``match_near`` with
  ``explore=False``), the neighbouring lengths only where its match drops;
- OpenCV runs single-threaded inside ``track_auto`` and its setting is restored after;
- ``FramePass`` reads the header from its own capture: the same as ``probe_video``;
- the smeared template is computed once per point of the blur grid (``Matcher.blurred``) and
  kept: the same template and terms as smearing afresh at that point, the oldest dropped first.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tbexp.sources.video._match_kernels import kernel_terms
from tbexp.sources.video.io import FramePass, opencv_threads, probe_video
from tbexp.sources.video.locate import match_template
from tbexp.sources.video.match import BLUR_CACHE, BLUR_QUANTUM, BLUR_STEP, Matcher, match_near


def _bob(side: int = 31, r: float = 11.0) -> np.ndarray:
    yy, xx = np.mgrid[0:side, 0:side].astype(np.float32)
    c = 0.5 * (side - 1)
    return (210 - 150 * np.clip(r + 0.5 - np.hypot(xx - c, yy - c), 0, 1)).astype(np.float32)


def _scene(rng, bob_xy, shape=(300, 420), distractors=6):
    """A textured frame with the bob at ``bob_xy`` and a few smaller dark blobs (clutter)."""
    h, w = shape
    img = cv2.GaussianBlur(rng.normal(180, 25, shape).astype(np.float32), (0, 0), 2.0)
    gy, gx = np.mgrid[0:h, 0:w].astype(np.float32)
    for _ in range(distractors):
        x, y, r = rng.uniform(20, w - 20), rng.uniform(20, h - 20), rng.uniform(4, 7)
        img -= 90 * np.clip(r + 0.5 - np.hypot(gx - x, gy - y), 0, 1)
    img = np.minimum(img, 210 - 150 * np.clip(11.5 - np.hypot(gx - bob_xy[0], gy - bob_xy[1]), 0, 1) + 30 * rng.random(shape))
    return np.clip(img + rng.normal(0, 2, shape), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("masked", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_coarse_to_fine_search_finds_the_full_search_match(seed, masked):
    rng = np.random.default_rng(seed)
    t = _bob()
    mask = None
    if masked:
        yy, xx = np.mgrid[0:31, 0:31]
        mask = (np.hypot(xx - 15, yy - 15) <= 13).astype(np.float32)
    bob = (rng.uniform(60, 360), rng.uniform(60, 240))
    luma = _scene(rng, bob)
    matcher = Matcher(t, 1, luma.shape, mask)
    got = matcher.at(luma, 210.0, 150.0, 200.0)  # the whole frame: the coarse-to-fine path
    full = match_template(luma.astype(np.float32), t, mask)
    assert got[0] == pytest.approx(full.x, abs=1e-3) and got[1] == pytest.approx(full.y, abs=1e-3)
    assert got[2] == pytest.approx(full.score, abs=1e-4)
    assert got[0] == pytest.approx(bob[0], abs=0.3) and got[1] == pytest.approx(bob[1], abs=0.3)


def _smeared_frame(t, x, y, vx, vy, frac, shape=(200, 260)):
    """A frame with the bob at (x, y), smeared over ``frac`` of its motion (vx, vy)."""
    m = Matcher(t, 1, shape)
    bob, _ = m.smeared(frac * vx, frac * vy)
    img = np.full(shape, 210.0, np.float32)
    s = t.shape[0]
    x0, y0 = int(round(x)) - s // 2, int(round(y)) - s // 2
    img[y0 : y0 + s, x0 : x0 + s] = bob
    return img.astype(np.uint8)


def test_single_blur_length_is_kept_while_its_match_holds():
    t = _bob()
    luma = _smeared_frame(t, 130, 100, 12.0, 0.0, 0.5)
    m = Matcher(t, 1, luma.shape)
    hist = [(0, 106.0, 100.0), (1, 118.0, 100.0)]
    pred = (130.0, 100.0, 12.0)
    hit, frac = match_near(m, luma, hist, pred, 3.0, 0.5, explore=False, last_score=0.99)
    assert frac == 0.5 and hit[2] > 0.95
    assert hit[0] == pytest.approx(130.0, abs=0.3)


def test_a_dropped_match_explores_the_neighbouring_blur_lengths():
    t = _bob()
    luma = _smeared_frame(t, 130, 100, 12.0, 0.0, 0.75)  # the exposure is longer than the last length says
    m = Matcher(t, 1, luma.shape)
    hist = [(0, 106.0, 100.0), (1, 118.0, 100.0)]
    pred = (130.0, 100.0, 12.0)
    single, _ = match_near(m, luma, hist, pred, 3.0, 0.25, explore=False, last_score=0.0)  # no drop: kept
    hit, frac = match_near(m, luma, hist, pred, 3.0, 0.25, explore=False, last_score=single[2] + 0.2)
    assert frac == pytest.approx(0.25 + BLUR_STEP)  # it moved one step toward the truth
    assert hit[2] > single[2]


def test_opencv_threads_are_one_inside_and_restored_after():
    before = cv2.getNumThreads()
    with opencv_threads(1):
        assert cv2.getNumThreads() == 1
    assert cv2.getNumThreads() == before
    with opencv_threads(None):
        assert cv2.getNumThreads() == before


def test_framepass_reads_the_header_of_probe_video(tmp_path):
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 48.0, (64, 48))
    for k in range(9):
        vw.write(np.full((48, 64, 3), 20 * k, np.uint8))
    vw.release()
    fp = FramePass(str(path))
    try:
        assert fp.info == probe_video(path)
    finally:
        fp.close()


def test_score_at_with_the_motion_blur_equals_opencv_on_the_smeared_template():
    t = _bob()
    yy, xx = np.mgrid[0:31, 0:31]
    mask = (np.hypot(xx - 15, yy - 15) <= 13).astype(np.float32)
    luma = _smeared_frame(t, 130, 100, 14.0, 6.0, 0.6)
    m = Matcher(t, 1, luma.shape, mask)
    blurred = m.score_at(luma, 130.0, 100.0, (0.6 * 14.0, 0.6 * 6.0))
    st, sm = m.smeared(0.6 * 14.0, 0.6 * 6.0)
    region = luma[100 - 15 : 100 + 16, 130 - 15 : 130 + 16].astype(np.float32)
    want = float(cv2.matchTemplate(region, st, cv2.TM_CCOEFF_NORMED, mask=sm)[0, 0])
    assert blurred == pytest.approx(want, abs=2e-4)
    assert blurred > m.score_at(luma, 130.0, 100.0) + 0.05  # the sharp template fits the smeared bob worse


def test_blurred_template_is_the_smear_at_the_nearest_grid_point():
    yy, xx = np.mgrid[0:31, 0:31]
    mask = (np.hypot(xx - 15, yy - 15) <= 13).astype(np.float32)
    m = Matcher(_bob(), 1, (200, 260), mask)
    v = (4.3 * BLUR_QUANTUM + 0.04, -2.6 * BLUR_QUANTUM)
    t, tm, terms = m.blurred(*v)
    want_t, want_m = m.smeared(4 * BLUR_QUANTUM, -3 * BLUR_QUANTUM)
    assert np.array_equal(t, want_t) and np.array_equal(tm, want_m)
    for got, want in zip(terms, kernel_terms(want_t, want_m), strict=True):
        assert np.array_equal(np.asarray(got), np.asarray(want))


def test_blurred_template_is_kept_for_the_same_grid_point():
    m = Matcher(_bob(), 1, (200, 260))
    first = m.blurred(3.0, 1.0)
    assert m.blurred(3.0 + 0.4 * BLUR_QUANTUM, 1.0 - 0.4 * BLUR_QUANTUM) is first
    assert m.blurred(3.0 + 0.6 * BLUR_QUANTUM, 1.0) is not first


def test_blurred_cache_drops_the_oldest_grid_point_first():
    m = Matcher(_bob(), 1, (200, 260))
    kept = [m.blurred(2.0 + i * BLUR_QUANTUM, 0.0) for i in range(BLUR_CACHE)]
    assert m.blurred(2.0, 0.0) is kept[0]  # full, not past it: all kept
    m.blurred(-5.0, -5.0)
    assert m.blurred(2.0 + BLUR_QUANTUM, 0.0) is kept[1]  # the second oldest is still kept
    assert m.blurred(2.0, 0.0) is not kept[0]  # the oldest went


def test_search_is_centred_on_the_prediction_plus_the_template_offset():
    rng = np.random.default_rng(7)
    luma = _scene(rng, (130.0, 100.0), distractors=0)
    m = Matcher(_bob(), 1, luma.shape)
    hist = [(0, 125.0, 100.0), (1, 125.0, 100.0)]  # the followed point (a silhouette centre) 5 px from the template's match
    pred = (125.0, 100.0, 0.0)
    off, _ = match_near(m, luma, hist, pred, 2.0, 0.0)
    on, _ = match_near(m, luma, hist, pred, 2.0, 0.0, offset=(5.0, 0.0))
    assert off[3]  # without the offset the peak lies past the region: on its border
    assert not on[3] and on[0] == pytest.approx(130.0, abs=0.3) and on[1] == pytest.approx(100.0, abs=0.3)


def test_a_frame_without_a_silhouette_stays_on_the_silhouette_track():
    from tbexp.sources.video.track import _on_silhouette

    raw = (100.0, 50.0, 0.9, False)
    hit, offset = _on_silhouette(raw, (98.5, 56.0, 0.9, False), True, (0.0, 0.0))
    assert hit == (98.5, 56.0, 0.9, False) and offset == pytest.approx((1.5, -6.0))
    nxt, kept = _on_silhouette((90.0, 52.0, 0.8, False), (90.0, 52.0, 0.8, False), False, offset)
    assert nxt[:2] == pytest.approx((88.5, 58.0)) and nxt[2:] == (0.8, False) and kept == offset
    assert _on_silhouette(None, None, False, offset) == (None, offset)
