"""``method="auto"`` on bad clips: one clear error naming the file and the frame.

The clips are drawn frame by frame with OpenCV (discs on a textured background) and
written/decoded by OpenCV (MJPG), so that each fault is exactly the one under test.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import tbexp
from tbexp.sources import CalibrationError, TrackLostError, VideoError, render_video, track_video
from tbexp.sources.render import BALLS, make_background

W, H, FPS = 480, 270, 60.0


def _write(path, frames):
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    for f in frames:
        wr.write(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    wr.release()
    return path


def _frames(n, positions, *, bg=None, shift=None, r=12):
    """``positions(k)`` → list of (x, y) discs in frame k; ``shift(k)`` pans the background."""
    base = make_background((W + 80, H + 80), "texture", seed=1) if bg is None else bg
    out = []
    for k in range(n):
        dx, dy = shift(k) if shift else (0, 0)
        img = base[40 + dy : 40 + dy + H, 40 + dx : 40 + dx + W].copy()
        for x, y in positions(k):
            x, y = x - dx, y - dy  # a moving camera moves everything in view
            cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), r * 16, 230.0, -1, cv2.LINE_AA, shift=4)
        out.append(np.clip(img, 0, 255).astype(np.uint8))
    return out


def _swing(k, x0=240.0, pivot_y=-600.0, arm=800.0, amp=0.12, period=2.0):
    th = amp * np.cos(2 * np.pi * k / FPS / period)
    return x0 + arm * np.sin(th), pivot_y + arm * np.cos(th)


def test_no_moving_object(tmp_path):
    path = _write(tmp_path / "still.avi", _frames(120, lambda k: [(240.0, 150.0)]))
    with pytest.raises(TrackLostError, match="no moving object") as exc:
        track_video(path)
    assert exc.value.path == str(path) and exc.value.frame == 0 and "frame 0" in str(exc.value)


def test_a_moving_camera_without_a_stable_background_is_refused():
    """Every frame a new texture (nothing stays put): the camera's motion cannot be measured, one line names the frame."""
    from tbexp.sources.video.detect import LookFrames, detect_bob

    rng = np.random.default_rng(5)
    look = LookFrames(1, 40)
    for k in range(40):
        img = cv2.GaussianBlur((rng.random((H, W)) * 255).astype(np.float32), (0, 0), 2.0) * 3 - 255
        x, y = _swing(k)
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), 12 * 16, 230.0, -1, cv2.LINE_AA, shift=4)
        look.add(np.clip(img, 0, 255).astype(np.uint8))
    with pytest.raises(TrackLostError, match="the camera moves and no stable background was found") as exc:
        detect_bob(look, list(range(40)), 1, path="shaken.avi", movers="camera")
    assert exc.value.path == "shaken.avi" and exc.value.frame == 0 and "\n" not in str(exc.value)


def test_a_clip_shorter_than_one_period(tmp_path):
    path = _write(tmp_path / "short.avi", _frames(60, lambda k: [_swing(k)]))  # 1 s of a 2 s period
    with pytest.raises(VideoError, match="shorter than one period") as exc:
        track_video(path)
    assert exc.value.path == str(path) and exc.value.frame == 59


def test_a_bob_on_a_spring_is_not_a_pendulum(tmp_path):
    spring = lambda k: [(240.0, 135.0 + 60 * np.cos(2 * np.pi * k / FPS / 1.5))]  # noqa: E731
    path = _write(tmp_path / "spring.avi", _frames(240, spring))
    with pytest.raises(CalibrationError, match="spring") as exc:
        track_video(path)
    assert exc.value.path == str(path) and exc.value.frame == 239


def test_a_clean_clip_of_the_same_kind_tracks(tmp_path):
    """The control: the same drawing, one swinging disc, works (so the errors above are the faults)."""
    path = _write(tmp_path / "ok.avi", _frames(240, lambda k: [_swing(k)]))
    rec = track_video(path)
    k = np.arange(240)
    th_true = 0.12 * np.cos(2 * np.pi * k / FPS / 2.0)
    assert np.degrees(np.sqrt(np.mean((rec.theta - th_true) ** 2))) < 0.1
    assert rec.meta["arm_px"] == pytest.approx(800.0, rel=0.02)
    assert rec.meta["period"] == pytest.approx(2.0, rel=0.005)
    assert rec.meta["scale_method"].startswith("small-amplitude period")


def test_a_video_dataset_keeps_going_past_a_failed_clip(tmp_path):
    from helpers import compose_cfg

    from tbexp.experiment.run.runner import run_study

    root = tmp_path / "videos"
    d = root / "case2" / "8deg"
    d.mkdir(parents=True)
    sim = tbexp.simulate("case2", 8.0, duration=60.0, rate=240.0, settle=2.0)
    render_video(sim, d / "rep01.mp4", fps=30.0, scale_px_per_m=700.0, resolution=(640, 360), background="wall",
                 seed=2, **BALLS["red"])
    _write(d / "rep02.avi", _frames(120, lambda k: [(240.0, 150.0)]))  # nothing moves
    (d / "rep03.mp4").write_bytes(b"not a video")
    cfg = compose_cfg(["progress=false", "tracking.enabled=false", "figures.curve_points=2", "case=case2",
                       "source=video", f"source.root={root}"], runs_dir=tmp_path / "runs")
    out = run_study(cfg)
    res = sorted(out.results, key=lambda r: r.repeat)
    assert len(res) == 3
    ok, still, broken = res
    assert ok.ok, ok.errors
    assert "no moving object" in still.errors["source"] and "rep02.avi" in still.errors["source"]
    assert "rep03.mp4" in broken.errors["source"]
    assert ok.info["sanity_frequency_ratio"] == pytest.approx(1.0, abs=0.02)
    assert ok.info["sanity_settled"] == 1.0


def test_a_shadow_moving_in_step_is_not_a_second_object(tmp_path):
    base = make_background((W + 80, H + 80), "texture", seed=1)
    frames = []
    for k in range(240):
        img = base[40 : 40 + H, 40 : 40 + W].copy()
        x, y = _swing(k)
        shadow = np.zeros_like(img)
        cv2.circle(shadow, (int(round((x + 22) * 16)), int(round((y + 9) * 16))), 15 * 16, 1.0, -1, cv2.LINE_AA, shift=4)
        img *= 1.0 - 0.4 * cv2.GaussianBlur(shadow, (0, 0), 3.0)  # a soft shadow on the wall, behind the bob
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), 12 * 16, 230.0, -1, cv2.LINE_AA, shift=4)
        frames.append(np.clip(img, 0, 255).astype(np.uint8))
    rec = track_video(_write(tmp_path / "shadow.avi", frames))
    th_true = 0.12 * np.cos(2 * np.pi * np.arange(240) / FPS / 2.0)
    # the shadow touches the bob's outline (what a uniform bob is matched by): 0.12° rms here
    assert np.degrees(np.sqrt(np.mean((rec.theta - th_true) ** 2))) < 0.3
