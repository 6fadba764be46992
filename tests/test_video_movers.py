"""Scenes with more than one mover, hints that are honoured, and moving cameras (issue #25).

Each clip is drawn with plain OpenCV (discs swinging on circles, a hand, in front of the
renderer's textured background; a moving camera shifts the whole view) and written/decoded
by OpenCV (MJPG): each one is a failure class of the real recordings, reproduced without
them. The truth is the drawn positions.
"""

from __future__ import annotations

import re

import cv2
import numpy as np
import pytest

from tbexp.sources import TrackLostError, track_video
from tbexp.sources.render import make_background
from tbexp.sources.video.track import track_auto

W, H = 480, 270


def _write(path, frames, fps):
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (W, H))
    for f in frames:
        wr.write(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    wr.release()
    return str(path)


def _swing(t, x0, amp, period, pivot_y=-500.0, arm=700.0, phase=0.0):
    th = amp * np.cos(2 * np.pi * t / period + phase)
    return x0 + arm * np.sin(th), pivot_y + arm * np.cos(th)


def _clip(path, n, fps, movers, *, shift=None, r=12, exposure=0.0, seed=1, substeps=8):
    """``movers(t)`` → ``[(x, y, r, level), ...]`` at time ``t`` (s); ``shift(k)`` → the camera's offset (px, float).

    With ``exposure`` (s), each disc is the mean of its images over the exposure (motion blur).
    """
    base = cv2.GaussianBlur(make_background((W + 120, H + 120), "texture", seed=seed).astype(np.float32), (0, 0), 1.0)
    for k in range(n):
        dx, dy = shift(k) if shift else (0.0, 0.0)
        m = np.float32([[1, 0, -60 - dx], [0, 1, -60 - dy]])
        img = cv2.warpAffine(base, m, (W, H), flags=cv2.INTER_LINEAR)
        ts = [k / fps] if exposure == 0 else list(k / fps + exposure * (np.arange(substeps) / (substeps - 1) - 0.5))
        acc = np.zeros_like(img)
        for t in ts:
            layer = img.copy()
            for x, y, rr, level in movers(t):
                cv2.circle(layer, (int(round((x - dx) * 16)), int(round((y - dy) * 16))), int(round(rr * 16)), level,
                           -1, cv2.LINE_AA, shift=4)
            acc += layer
        yield np.clip(acc / len(ts), 0, 255).astype(np.uint8)


def _period(t, x):
    v = x - np.median(x)
    k = np.nonzero((v[:-1] < 0) & (v[1:] >= 0))[0]
    tc = t[k] - v[k] * (t[k + 1] - t[k]) / (v[k + 1] - v[k])
    return float(np.median(np.diff(tc)))


def _agrees(trk, truth_x, fps, period):
    """The track follows ``truth_x`` (px per frame, from frame 0): correlation and period."""
    k = trk.frames
    ok = np.isfinite(trk.x_px)
    xt = np.asarray(trk.x_image if trk.x_image is not None else trk.x_px)
    corr = np.corrcoef(xt[ok], truth_x[k[ok]])[0, 1]
    assert corr >= 0.999
    assert _period(k[ok] / fps, xt[ok]) == pytest.approx(period, rel=0.01)


FPS = 30.0
N = 120
A = {"x0": 170.0, "amp": 0.13, "period": 1.0}  # the larger swing (182 px)
# the smaller one (98 px), 25 px beyond the first one's reach
B = {"x0": 370.0, "amp": 0.07, "period": 1.3, "phase": 1.0}


def _two_pendulums(t):
    return [(*_swing(t, **A), 12, 235.0), (*_swing(t, **B), 12, 20.0)]


@pytest.fixture(scope="module")
def two_pendulums(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("movers") / "two.avi", _clip(None, N, FPS, _two_pendulums), FPS)


def _truth_x(params, n=N, fps=FPS):
    return np.array([_swing(k / fps, **params)[0] for k in range(n)])


def test_two_pendulums_are_both_found_and_the_largest_swing_is_tracked(two_pendulums):
    trk = track_auto(two_pendulums)
    cands = trk.detection.candidates
    pend = [c for c in cands if c.is_pendulum]
    assert len(pend) >= 2
    assert "largest swing" in trk.detection.choice
    _agrees(trk, _truth_x(A), FPS, A["period"])
    # the candidates' periods and swings are the drawn ones
    near_b = min(pend, key=lambda c: abs(c.start[0] - _truth_x(B)[c.positions[0][0]]))
    assert near_b.period_frames / FPS == pytest.approx(B["period"], rel=0.1)


def test_bob_2_tracks_the_other_pendulum(two_pendulums):
    trk = track_auto(two_pendulums, bob=2)
    _agrees(trk, _truth_x(B), FPS, B["period"])


def test_the_start_hint_is_honoured(two_pendulums):
    x, y = _swing(0.0, **B)
    trk = track_auto(two_pendulums, start_px=(x, y))
    _agrees(trk, _truth_x(B), FPS, B["period"])


def test_a_bob_number_beyond_the_candidates_is_one_line_listing_them(two_pendulums):
    with pytest.raises(TrackLostError, match=r"bob 9: there are \d candidates \(1: near") as exc:
        track_auto(two_pendulums, bob=9)
    assert "\n" not in str(exc.value) and exc.value.path == two_pendulums


def test_a_hand_is_not_the_bob(tmp_path):
    """A large dark blob that moves without swinging (a hand reaching, resting) beside the pendulum."""
    def scene(t):
        hand = (400.0 + 25.0 * np.sin(0.7 * t) + 6.0 * np.sin(5.3 * t), 200.0 + 10.0 * t, 30, 25.0)
        return [(*_swing(t, **A), 12, 235.0), hand]

    path = _write(tmp_path / "hand.avi", _clip(None, N, FPS, scene), FPS)
    trk = track_auto(path)
    assert len(trk.detection.candidates) >= 2
    _agrees(trk, _truth_x(A), FPS, A["period"])


def test_no_pendulum_is_an_error_listing_the_candidates_whose_hint_works(tmp_path):
    """Two blobs that drift without swinging: tbexp cannot decide; the hint it suggests selects one."""
    def scene(t):
        return [(120.0 + 30.0 * t, 130.0, 14, 235.0), (380.0, 60.0 + 25.0 * t, 14, 20.0)]

    path = _write(tmp_path / "drift.avi", _clip(None, N, FPS, scene), FPS)
    with pytest.raises(TrackLostError, match="no moving object swings like a pendulum") as exc:
        track_auto(path)
    msg = str(exc.value)
    assert "\n" not in msg and "1: near (" in msg and "2: near (" in msg
    hint = tuple(float(v) for v in re.search(r"--start (-?\d+),(-?\d+)", msg).groups())
    det = track_auto(path, start_px=hint).detection
    assert np.hypot(det.x - hint[0], det.y - hint[1]) < 20


def test_a_drifting_camera_is_followed_and_the_angle_is_about_the_fixed_pivot(tmp_path):
    """The view drifts slowly and smoothly (up to 12 px); the bob is tracked in the scene's px."""
    fps, n = 30.0, 150
    drift = lambda k: (12.0 * np.sin(np.pi * k / n), 5.0 * (1 - np.cos(np.pi * k / n)))  # noqa: E731
    path = _write(tmp_path / "drift.avi", _clip(None, n, fps, lambda t: [(*_swing(t, **A), 12, 235.0)], shift=drift), fps)
    trk = track_auto(path)
    assert trk.camera is not None
    assert trk.camera_shift_px == pytest.approx(max(np.hypot(*drift(k)) for k in range(n)), abs=1.0)
    k = trk.frames
    sx, sy = np.array([_swing(j / fps, **A) for j in k]).T
    assert np.median(np.hypot(trk.x_px - sx, trk.y_px - sy)) < 1.0  # the scene's px: the drift removed
    rec = track_video(path)
    th_true = A["amp"] * np.cos(2 * np.pi * k / fps / A["period"])
    assert abs(np.corrcoef(rec.theta, th_true)[0, 1]) >= 0.9999
    # the swing as on a fixed camera (whose arc fit gives the arm 1.3 % short here too: not this test's subject)
    assert np.ptp(rec.theta) == pytest.approx(2 * A["amp"], rel=0.02)
    assert rec.meta["quality"]["camera_followed"] and rec.meta["quality"]["camera_shift_px"] > 10


@pytest.mark.parametrize("hand", [True, False], ids=["beside a hand", "alone"])
def test_a_15px_blurred_bob_at_25fps_follows_the_arc(tmp_path, hand):
    """A 15 px bob streaked by motion blur (half the frame interval): the track is the streak's middle.

    Beside a hand it is found among the movers and followed by its motion; alone, by the
    template and silhouette path.
    """
    fps, n = 25.0, 100
    # about 7 bob sizes a frame at the bottom
    big = {"x0": 240.0, "amp": 0.35, "period": 1.33, "pivot_y": -400.0, "arm": 620.0}

    def scene(t):
        bob = [(*_swing(t, **big), 7.5, 235.0)]
        return bob + [(430.0 + 8.0 * np.sin(1.3 * t), 230.0, 22, 30.0)] if hand else bob

    path = _write(tmp_path / "blur.avi", _clip(None, n, fps, scene, exposure=0.5 / fps, substeps=12), fps)
    trk = track_auto(path)
    assert trk.localisation == "motion" if hand else trk.localisation != "motion"
    k = trk.frames
    sx, sy = np.array([_swing(j / fps, **big) for j in k]).T  # the middle of the exposure
    ok = np.isfinite(trk.x_px)
    assert ok.mean() >= 0.95
    err = np.hypot(trk.x_px[ok] - sx[ok], trk.y_px[ok] - sy[ok])
    assert np.median(err) < 1.5 and np.percentile(err, 95) < 4.0


def test_the_sheet_and_overlay_show_each_candidate_and_why_the_bob_was_chosen(two_pendulums, tmp_path):
    from tbexp.sources.video.overlay import _choice_caption, write_overlay

    rec = track_video(two_pendulums, figures=True)
    q = rec.meta["quality"]
    assert q["bob"] == 1 and len(q["candidates"]) >= 2
    caption = _choice_caption(q)
    assert "largest swing" in caption and f"2: {q['candidates'][1]['swing_px']:.0f} px" in caption
    assert rec.meta["figures"]["video_track.png"][:8] == b"\x89PNG\r\n\x1a\n"
    out = write_overlay(rec, tmp_path / "overlay.avi", codec="MJPG")
    ok, frame = cv2.VideoCapture(out).read()
    assert ok
    for j, c in enumerate(q["candidates"][:2]):  # the square's left edge: red for the bob, cyan for the other
        x, y = (int(round(v)) for v in c["start_px"])
        b, g, r = frame[y - 8 : y + 9, x - 9].astype(float).mean(axis=0)
        assert (r - b > 40) if j == 0 else (b - r > 40), (j, b, g, r)


def test_tbexp_track_lists_the_candidates_and_tracks_the_one_named(two_pendulums, capsys):
    from tbexp.cli.commands.video import main

    assert main(["track", two_pendulums, "--bob", "2"]) == 0
    out = capsys.readouterr().out
    assert "candidate 1: near (" in out and "candidate 2 (tracked): near (" in out
    assert "tracking candidate 2, as asked (bob=2)" in out
    period = float(re.search(r"\), period (\d+\.\d+) s", out).group(1))  # the tracked pendulum's, from its whole track
    assert period == pytest.approx(B["period"], rel=0.01)
