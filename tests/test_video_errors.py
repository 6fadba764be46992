"""Bad video input: each a clear error (a ValueError) naming the file, and the frame."""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.record import Record
from tbexp.sources import (
    FrameRateError,
    TrackLostError,
    VideoError,
    render_video,
    track_video,
)

SCALE = 3900.0
RES = (480, 360)


def _record(theta: np.ndarray, rate: float = 240.0) -> Record:
    t = np.arange(theta.size) / rate
    z = np.zeros_like(t)
    return Record(t, theta, z, z, meta={"rate": rate})


@pytest.fixture(scope="module")
def small_clip(tmp_path_factory):
    """A short clip at small amplitude that fits a 480×360 frame."""
    sim = tbexp.simulate("case1", 1.0, duration=1.0, rate=240.0)
    path = tmp_path_factory.mktemp("err") / "small.mp4"
    truth = render_video(sim, path, scale_px_per_m=SCALE, resolution=RES, seed=1)
    return path, truth


def test_not_a_video(tmp_path):
    path = tmp_path / "notes.mp4"
    path.write_text("this is not a video\n" * 100)
    with pytest.raises(VideoError) as exc:
        track_video(path)
    assert str(path) in str(exc.value) and exc.value.path == str(path)
    assert isinstance(exc.value, ValueError)


def test_missing_file(tmp_path):
    with pytest.raises(VideoError, match="does not exist"):
        track_video(tmp_path / "nowhere.mp4")


def test_truncated_video_names_the_frame(tmp_path):
    sim = tbexp.simulate("case1", 1.0, duration=0.5, rate=240.0)
    full = tmp_path / "full.avi"
    truth = render_video(sim, full, scale_px_per_m=SCALE, resolution=RES, codec="MJPG", seed=2)
    data = full.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: int(0.6 * len(data))])
    with pytest.raises(VideoError, match="truncated") as exc:
        track_video(cut, method="paper", scale_px_per_m=SCALE, rest_px=truth.rest_px)
    assert exc.value.path == str(cut)
    assert 0 < exc.value.frame < truth.n_frames
    assert f"frame {exc.value.frame}" in str(exc.value)


def test_truncated_mp4_is_reported_unreadable(tmp_path, small_clip):
    path, _ = small_clip
    data = path.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])  # an mp4 cut short loses its index (moov)
    with pytest.raises(VideoError) as exc:
        track_video(cut)
    assert str(cut) in str(exc.value)


def test_fps_mismatch_is_an_error_unless_confirmed(small_clip):
    path, truth = small_clip
    with pytest.raises(FrameRateError, match="disagrees") as exc:
        track_video(path, method="paper", fps=120.0, scale_px_per_m=SCALE, rest_px=truth.rest_px)
    assert exc.value.path == str(path)
    rec = track_video(path, method="paper", fps=120.0, confirm_fps=True, scale_px_per_m=SCALE, rest_px=truth.rest_px)
    assert rec.rate == 120.0 and rec.t[1] == pytest.approx(1 / 120.0)
    assert rec.meta["fps_file"] == pytest.approx(240.0)
    # agreeing fps is fine without confirmation
    assert track_video(path, method="paper", fps=240.0, scale_px_per_m=SCALE, rest_px=truth.rest_px).rate == 240.0


def test_point_jumping_out_of_the_window_names_the_frame(tmp_path):
    theta = np.full(60, 0.0)
    theta[30:] = 0.03  # 137 px in one frame: far outside the 60 px window
    path = tmp_path / "jump.mp4"
    render_video(_record(theta), path, scale_px_per_m=SCALE, resolution=RES, rest_px=(200.0, 200.0),
                 exposure=0.0, seed=3)
    with pytest.raises(TrackLostError) as exc:
        track_video(path, method="paper", scale_px_per_m=SCALE, rest_px=(200.0, 200.0))
    assert exc.value.frame == 30 and exc.value.path == str(path)
    assert "window" in str(exc.value)


def test_point_leaving_the_frame_names_the_frame(tmp_path):
    n = 240
    theta = np.linspace(0.0, 0.09, n)  # drifts right: 0.09 rad ≈ 410 px
    path = tmp_path / "exit.mp4"
    truth = render_video(_record(theta), path, scale_px_per_m=SCALE, resolution=RES, rest_px=(150.0, 200.0), seed=4)
    with pytest.raises(TrackLostError, match="left the frame") as exc:
        track_video(path, method="paper", scale_px_per_m=SCALE, rest_px=(150.0, 200.0))
    # the 60 px window (plus the smoothing margin) reaches the right edge
    k = exc.value.frame
    assert truth.x_px[k] + 30 + 7 >= RES[0] - 1.5
    assert truth.x_px[k - 2] + 30 + 7 < RES[0] + 1.5


def test_no_ball_in_the_first_frame(tmp_path):
    path = tmp_path / "empty.mp4"
    render_video(_record(np.zeros(20)), path, scale_px_per_m=SCALE, resolution=RES, rest_px=(-500.0, 200.0), seed=5)
    with pytest.raises(TrackLostError) as exc:
        track_video(path, method="paper")
    assert exc.value.frame == 0 and str(path) in str(exc.value)
