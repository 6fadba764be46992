"""The detection look's shortcuts leave its result as it was: the same ``Detection``, the same errors.

``detect_bob`` (``method="auto"``'s first look) takes shortcuts that are exact, not
approximations: ``camera_motion`` skips a step whose corners cannot pass Lucas–Kanade's
eigenvalue test before picking them (``lk_texture``) or before following them (the level-0
test alone); the noise threshold is 6 levels by a count when the noise is low; the median's
pass finds the moving pixels for that threshold; the median background goes through the part
of the sorting network the middle depends on; the bob's core is closed and filled in one
compiled pass; its circle is fitted on its region; the look's frames are kept as block sums.

Here each clip is detected twice: as it is, and along the previous path (the look's frames as
float frames, ``normalise_brightness(reduce_block(...))``, and every shortcut replaced by the
plain operation it stands for). The clips are drawn with OpenCV: a disc swinging in front of a
plain wall, a textured one, a wall with a few textured patches, a noisy one (a threshold above
6 levels), a large bob, a longer look (a median of every third frame), and the three errors.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tbexp.sources import TrackLostError
from tbexp.sources.render import make_background
from tbexp.sources.video import _blobs as B
from tbexp.sources.video import _motion as M
from tbexp.sources.video import _reference as R
from tbexp.sources.video import camera as C
from tbexp.sources.video import detect as D
from tbexp.sources.video._morphology import closed_filled
from tbexp.sources.video.locate import fill_holes
from tbexp.sources.video.look import LookFrames, normalise_brightness
from tbexp.sources.video.match import reduce_block

FPS = 30.0


def _swing(k, x0, amp=0.12, period=1.4, arm=900.0, pivot_y=-700.0):
    th = amp * np.cos(2 * np.pi * k / FPS / period)
    return x0 + arm * np.sin(th), pivot_y + arm * np.cos(th)


def _wall(kind, shape, seed):
    h, w = shape
    if kind == "texture":
        return make_background((w, h), "texture", seed=seed).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w]
    wall = (110.0 + 15.0 * xx / w + 8.0 * yy / h).astype(np.float32)
    if kind == "faint":  # a texture of a tenth of the contrast: corners to pick, too faint for the tracker
        tex = make_background((w, h), "texture", seed=seed).astype(np.float32)
        wall += 0.1 * (tex - tex.mean())
    if kind == "patches":  # a plain wall with a few textured things on it (a frame, a shelf)
        tex = make_background((w, h), "texture", seed=seed).astype(np.float32)
        for x0, y0, s in ((0.08, 0.15, 0.10), (0.75, 0.60, 0.12), (0.40, 0.78, 0.08)):
            ys, xs = slice(int(y0 * h), int((y0 + s) * h)), slice(int(x0 * w), int((x0 + s) * w))
            wall[ys, xs] = tex[ys, xs]
    return wall


def _clip(kind="plain", *, shape=(360, 640), n=48, bobs=None, r=14, noise=1.5, pan=0.0, seed=0):
    """``n`` luma frames: discs (``bobs(k)`` → their centres) in front of a wall, noise, a pan of ``pan`` px a frame."""
    h, w = shape
    rng = np.random.default_rng(seed)
    base = _wall(kind, (h + 40, w + 80), seed)
    bobs = bobs or (lambda k: [_swing(k, 0.5 * w)])
    out = []
    for k in range(n):
        dx = pan * k
        m = np.float32([[1, 0, -dx - 40], [0, 1, -20]])
        img = cv2.warpAffine(base, m, (w, h), flags=cv2.INTER_LINEAR)
        for x, y in bobs(k):
            cv2.circle(img, (int(round((x - dx) * 16)), int(round(y * 16))), r * 16, 225.0, -1, cv2.LINE_AA, shift=4)
        img = cv2.GaussianBlur(img, (0, 0), 0.8) + rng.normal(0.0, noise, (h, w)).astype(np.float32)
        out.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return out


def _look(frames, factor):
    """The look's frames as ``_track_start.look`` picks them (the first four, then every ``step``-th)."""
    n = len(frames)
    step = max(1, n // D.DETECT_FRAMES)
    idx = [k for k in range(n) if k < 4 or k % step == 0]
    return [frames[k] for k in idx], idx


def _detect(frames, factor, **kw):
    look = LookFrames(factor, len(frames))
    for f in frames:
        look.add(f)
    try:
        return D.detect_bob(look, list(range(len(frames))), factor, path="clip.avi", **kw)
    except TrackLostError as exc:
        return str(exc)


def _detect_previous(frames, factor, monkeypatch, **kw):
    """The previous path: float frames, and each shortcut replaced by the plain operation."""
    shape = frames[0].shape[0] // factor, frames[0].shape[1] // factor
    with monkeypatch.context() as mp:
        mp.setattr(C, "_too_plain", lambda *a: False)
        mp.setattr(C, "_too_few_pass", lambda *a: False)
        mp.setattr(D, "noise_threshold", lambda s: max(6.0 * (1.4826 * float(M.sample_median(s))), 6.0))
        mp.setattr(D, "median_network", M.sorting_network)

        def median_then_boxes(stack, inv, scales, step, pairs, out, guess, counts, boxes):
            noise = M.median_background(stack, inv, scales, step, pairs, out)
            thr = max(6.0 * (1.4826 * float(M.sample_median(noise))), 6.0)
            M.motion_boxes(stack, inv, scales, out, np.float32(thr), counts, boxes)
            return noise

        mp.setattr(D, "median_background", median_then_boxes)
        mp.setattr(B, "closed_filled", lambda core, el: fill_holes(cv2.morphologyEx(core, cv2.MORPH_CLOSE, el)) > 0)
        mp.setattr(B, "abs_difference", lambda fr, inv, sc, bg, y0, y1, x0, x1:
                   np.abs((fr[y0:y1, x0:x1].astype(np.float32) * inv) * sc - bg[y0:y1, x0:x1]))
        whole_circle = B.blob_circle

        def circle_on_the_whole_frame(region, offset):
            full = np.zeros(shape, np.uint8)
            full[offset[1] : offset[1] + region.shape[0], offset[0] : offset[0] + region.shape[1]] = region
            return whole_circle(full)

        mp.setattr(D, "blob_circle", circle_on_the_whole_frame)  # the bob's circle in detect_bob
        mp.setattr(B, "blob_circle", circle_on_the_whole_frame)  # and the start circle among movers
        floats = [normalise_brightness(reduce_block(f, factor)) for f in frames]
        try:
            return D.detect_bob(LookFrames.of(floats), list(range(len(frames))), factor, path="clip.avi", **kw)
        except TrackLostError as exc:
            return str(exc)


def _assert_same(new, old):
    if isinstance(old, str) or isinstance(new, str):
        assert new == old
        return
    assert (new.frame, new.factor) == (old.frame, old.factor)
    assert [p[0] for p in new.positions] == [p[0] for p in old.positions]
    np.testing.assert_allclose(np.array(new.positions), np.array(old.positions), rtol=0, atol=1e-9)
    np.testing.assert_allclose([new.x, new.y, new.size, new.changed_fraction],
                               [old.x, old.y, old.size, old.changed_fraction], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(new.background, old.background, rtol=0, atol=1e-4)


CLIPS = {
    "plain wall": {"kind": "plain"},
    "textured wall": {"kind": "texture"},
    "wall with patches": {"kind": "patches"},
    "faint texture": {"kind": "faint", "noise": 1.0},
    "noisy wall": {"kind": "plain", "noise": 9.0},
    "large bob": {"kind": "texture", "r": 50},  # its core wider than 64 px: closed and filled by OpenCV
    "small frames": {"kind": "texture", "shape": (270, 480)},
    "longer look": {"kind": "patches", "n": 75},
    "every frame": {"kind": "texture", "n": 40},  # 40 frames: the median of every second one
}


@pytest.mark.parametrize("name", list(CLIPS))
def test_detection_is_the_previous_one(name, monkeypatch):
    kw = dict(CLIPS[name])
    frames = _clip(**kw)
    factor = max(1, int(np.ceil(max(frames[0].shape) / D.DETECT_SIZE)))
    if name != "every frame":
        frames, _ = _look(frames, factor)
    new = _detect(frames, factor)
    assert not isinstance(new, str), new
    _assert_same(new, _detect_previous(frames, factor, monkeypatch))


@pytest.mark.parametrize("name, clip, message", [
    ("panning camera", {"kind": "texture", "pan": 1.0}, "the camera moves"),
    ("two objects", {"kind": "texture", "bobs": lambda k: [_swing(k, 180.0), _swing(k + 9, 470.0, period=0.9)]},
     "two moving objects"),
    ("nothing moves", {"kind": "patches", "bobs": lambda k: [(320.0, 200.0)]}, "no moving object"),
])
def test_errors_are_the_previous_ones(name, clip, message, monkeypatch):
    frames, _ = _look(_clip(**clip), 2)
    new = _detect(frames, 2)
    assert isinstance(new, str) and message in new
    assert new == _detect_previous(frames, 2, monkeypatch)


@pytest.mark.parametrize("kind, gftt_calls", [("plain", 0), ("faint", None)])
def test_the_shortcuts_are_taken(kind, gftt_calls, monkeypatch):
    """A plain wall: no camera step picks corners; a faint texture: none follows them; the noise needs no selection."""
    frames, _ = _look(_clip(kind, noise=1.0), 2)
    calls = {"gftt": 0, "lk": 0, "median": 0}
    gftt, lk, median = cv2.goodFeaturesToTrack, cv2.calcOpticalFlowPyrLK, M.sample_median

    def counted(name, fn):
        def call(*a, **k):
            calls[name] += name != "lk" or k.get("maxLevel") != 0
            return fn(*a, **k)
        return call

    monkeypatch.setattr(C.cv2, "goodFeaturesToTrack", counted("gftt", gftt))
    monkeypatch.setattr(C.cv2, "calcOpticalFlowPyrLK", counted("lk", lk))
    monkeypatch.setattr(B, "sample_median", counted("median", median))
    assert not isinstance(_detect(frames, 2), str)
    assert calls["lk"] == 0 and calls["median"] == 0
    assert calls["gftt"] == 0 if gftt_calls == 0 else calls["gftt"] > 0


# -- lk_texture against OpenCV's own test and the plain computation ---------------------------


def _plain_texture(gray, mask, win=15, min_eig=1e-3):
    """Where ``lk_texture`` sets a pixel, by the package's plain reference (whole-frame window sums, exact integers)."""
    out = np.empty(gray.shape, np.uint8)
    R.lk_texture(gray, mask, win, min_eig, 10**9, out)
    return out.astype(bool)


def _frames_for_texture():
    out = []
    for kind, noise in (("plain", 0.7), ("plain", 3.0), ("patches", 1.5), ("texture", 1.5)):
        f = _clip(kind, shape=(180, 320), n=1, noise=noise, seed=4)[0]
        mask = np.full(f.shape, 255, np.uint8)
        cv2.circle(mask, (160, 60), 30, 0, -1)
        out.append((f, mask))
    return out


def test_lk_texture_equals_the_plain_computation():
    for gray, mask in _frames_for_texture():
        got = np.empty(gray.shape, np.uint8)
        C.lk_texture(gray, mask, 15, 1e-3, 10**9, got)
        np.testing.assert_array_equal(got.astype(bool), _plain_texture(gray, mask))


def test_every_point_opencv_keeps_is_in_the_texture_map():
    """OpenCV's level-0 test (maxLevel=0, no iteration) on every pixel: what it keeps, lk_texture has set."""
    kept_somewhere = 0
    for gray, mask in _frames_for_texture():
        got = np.empty(gray.shape, np.uint8)
        C.lk_texture(gray, mask, 15, 1e-3, 10**9, got)
        ys, xs = np.nonzero(mask)
        pts = np.stack([xs, ys], axis=1).astype(np.float32).reshape(-1, 1, 2)
        _, st, _ = cv2.calcOpticalFlowPyrLK(gray, gray, pts, None, **C._LK_LEVEL0)
        kept = st.ravel() == 1
        assert np.all(got[ys[kept], xs[kept]] == 1)
        kept_somewhere += int(kept.sum())
        # and the full tracker keeps no point the level-0 test drops
        sample = np.arange(0, len(pts), 97)
        _, st_full, _ = cv2.calcOpticalFlowPyrLK(gray, gray, pts[sample], None, **C._LK)
        assert np.all(~(st_full.ravel() == 1) | kept[sample])
    assert kept_somewhere > 1000  # the textured frames have points that pass


def test_lk_texture_counts_cells_of_six_pixels_and_stops():
    gray, mask = _frames_for_texture()[3]
    got = np.empty(gray.shape, np.uint8)
    n_all = C.lk_texture(gray, mask, 15, 1e-3, 10**9, got)
    ys, xs = np.nonzero(got)
    assert n_all == len(set(zip((ys // 6).tolist(), (xs // 6).tolist(), strict=True)))
    assert C.lk_texture(gray, mask, 15, 1e-3, 12, got) == 12
    assert R.lk_texture(gray, mask, 15, 1e-3, 10**9, got) == n_all
    assert R.lk_texture(gray, mask, 15, 1e-3, 12, got) == 12
    plain = np.full((120, 160), 128, np.uint8)
    assert C.lk_texture(plain, np.full(plain.shape, 255, np.uint8), 15, 1e-3, 12, got[:120, :160].copy()) == 0


# -- the compiled pieces against the operations they replace ---------------------------------


def test_closed_filled_equals_closing_then_fill_holes():
    rng = np.random.default_rng(3)
    for k in range(600):
        h, w = (int(v) for v in rng.integers(1, 65, 2))
        m = (rng.random((h, w)) < rng.choice([0.05, 0.3, 0.6, 0.9])).astype(np.uint8)
        if k % 2:  # a disc with holes and a gap, anywhere (also across the edges)
            m = np.zeros((h, w), np.uint8)
            cv2.circle(m, (int(rng.integers(0, w)), int(rng.integers(0, h))), int(rng.integers(1, 30)), 1, -1)
            cv2.circle(m, (int(rng.integers(0, w)), int(rng.integers(0, h))), int(rng.integers(1, 6)), 0, -1)
            m[rng.random((h, w)) < 0.05] = 0
        want = R.closed_filled(m, B.DISC5)
        np.testing.assert_array_equal(want, fill_holes(cv2.morphologyEx(m, cv2.MORPH_CLOSE, B.DISC5)) > 0)
        np.testing.assert_array_equal(closed_filled(m, B.DISC5), want)


def test_abs_difference_equals_numpy():
    rng = np.random.default_rng(5)
    frame = rng.integers(0, 1020, (50, 70)).astype(np.uint16)
    bg = (rng.random((50, 70)) * 255).astype(np.float32)
    inv, sc = np.float32(0.25), np.float32(1.0371)
    want = R.abs_difference(frame, inv, sc, bg, 7, 33, 11, 60)
    np.testing.assert_array_equal(want, np.abs((frame[7:33, 11:60].astype(np.float32) * inv) * sc - bg[7:33, 11:60]))
    np.testing.assert_array_equal(M.abs_difference(frame, inv, sc, bg, 7, 33, 11, 60), want)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 16, 24, 26, 27, 33])
def test_median_network_places_the_median(n):
    rng = np.random.default_rng(n)
    pairs = M.median_network(n)
    assert len(pairs) <= len(M.sorting_network(n))
    for _ in range(200):
        v = rng.integers(0, 5, n).astype(float)
        for i, j in pairs:
            v[i], v[j] = min(v[i], v[j]), max(v[i], v[j])
        s = np.sort(v)
        assert (v[n // 2], v[(n - 1) // 2]) == (s[n // 2], s[(n - 1) // 2])


@pytest.mark.parametrize("n_frames", [5, 16, 26])
def test_median_pass_finds_the_same_boxes_as_motion_boxes(n_frames):
    rng = np.random.default_rng(n_frames)
    stack = rng.integers(400, 520, (n_frames, 40, 60)).astype(np.uint16)
    for k in range(n_frames):  # a block moving across
        stack[k, 10 + k % 7 : 18 + k % 7, 3 + 2 * k : 11 + 2 * k] += 200
    scales = (1 + 0.02 * rng.random(n_frames)).astype(np.float32)
    inv = np.float32(0.25)
    bg, counts, boxes = np.empty((40, 60), np.float32), np.empty(n_frames, np.int64), np.empty((n_frames, 4), np.int64)
    noise = M.median_background(stack, inv, scales, 1, M.median_network(n_frames), bg, np.float32(6.0), counts, boxes)
    bg2, counts2, boxes2 = np.empty_like(bg), np.empty_like(counts), np.empty_like(boxes)
    noise2 = M.median_background(stack, inv, scales, 1, M.sorting_network(n_frames), bg2)
    M.motion_boxes(stack, inv, scales, bg2, np.float32(6.0), counts2, boxes2)
    np.testing.assert_array_equal(bg, bg2)
    assert np.sort(noise).tolist() == np.sort(noise2).tolist()
    np.testing.assert_array_equal(counts, counts2)
    np.testing.assert_array_equal(boxes, boxes2)
    assert counts.min() > 0


def test_noise_threshold_equals_the_formula():
    rng = np.random.default_rng(2)
    edge = float(B._NOISE_AT_MOST_6)
    for k in range(400):
        n = int(rng.integers(1, 300))
        centre = rng.choice([0.2, edge, np.nextafter(np.float32(edge), np.float32(1)), 0.9, 2.0])
        v = np.abs(centre + rng.normal(0, rng.choice([0.0, 1e-7, 0.05]), n)).astype(np.float32)
        if k % 5 == 0:
            v[: n // 2 + 1] = np.float32(edge)
        assert B.noise_threshold(v) == max(6.0 * (1.4826 * float(np.median(v))), 6.0)
