"""Render → track on a synthetic Case 2 video at 11.2° (the accuracy the tracking must reach).

The video is written and decoded by OpenCV at test time (mp4v, 240 fps, Gaussian sensor
noise σ = 2 gray levels, optical blur, motion blur over half the frame interval, a textured
background). The frame is 1280×320 px at the full-HD pixel scale of the camera 14 in away
(3900 px/m: ball 198 px across), i.e. a crop of the 1080p frame that holds the whole swing.

The record lasts 28 s: the pendulum sticks at 27.5 s, so the envelope ends naturally
inside the record (a record cut mid-swing at 20 s gives the envelope a spurious last
maximum from the cut, which moves the bandwidth by ~2 % whatever the tracking; see
docs/video.md).
"""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.signal import time_bandwidth, velocity_acceleration
from tbexp.sources import render_video, track_video

# the slow tier (make test-slow, which CI runs): 6720 frames rendered at 1280x320 cost 30 s of CPU;
# the default tier's tracker accuracy checks are test_video_auto.py's shorter clips
pytestmark = pytest.mark.slow

SCALE = 3900.0
DURATION = 28.0


@pytest.fixture(scope="module")
def case2_video(tmp_path_factory):
    sim = tbexp.simulate("case2", 11.2, duration=DURATION, rate=240.0)
    path = tmp_path_factory.mktemp("video") / "case2_11.2deg.mp4"
    truth = render_video(sim, path, scale_px_per_m=SCALE, resolution=(1280, 320), noise=2.0, seed=11)
    tracked = track_video(path, method="paper")  # everything automatic: first location, scale, rest point, fps
    return sim, truth, tracked


def test_tracks_every_frame_at_the_file_rate(case2_video):
    sim, truth, rec = case2_video
    assert len(rec.t) == truth.n_frames == len(sim.t)
    assert rec.rate == pytest.approx(240.0)
    assert rec.meta["source"] == "video"
    assert rec.meta["tracking_min_contrast"] > 100


def test_angle_rms_error_within_0p02_deg(case2_video):
    sim, truth, rec = case2_video
    err_deg = np.degrees(rec.theta - truth.theta)
    rms = float(np.sqrt(np.mean(err_deg**2)))
    print(f"rms angle error {rms:.5f} deg, max {np.abs(err_deg).max():.5f} deg")
    assert rms <= 0.02


def test_pixel_scale_from_the_ball_within_1_percent(case2_video):
    _, _, rec = case2_video
    assert rec.meta["scale_method"].startswith("ball")
    rel = rec.meta["scale_px_per_m"] / SCALE - 1.0
    print(f"scale error {100 * rel:+.4f} %")
    assert abs(rel) <= 0.01


def test_rest_point_found(case2_video):
    _, truth, rec = case2_video
    rx, ry = rec.meta["rest_px"]
    assert abs(rx - truth.rest_px[0]) < 0.5 and abs(ry - truth.rest_px[1]) < 3.0


def test_bandwidth_and_storage_time_within_2_percent(case2_video):
    """Against the noise-free simulated angle taken through the same chain.

    The reference is the simulated θ (no video) differentiated and filtered exactly like a
    measurement (velocity_acceleration), so the comparison isolates what the video adds:
    rendering, noise, compression and tracking.
    """
    sim, _, rec = case2_video
    omega_ref, _ = velocity_acceleration(sim.t, sim.theta)
    ref = time_bandwidth(sim.t, omega_ref)
    got = time_bandwidth(rec.t, rec.omega)
    d_bw = got.bandwidth / ref.bandwidth - 1.0
    d_st = got.storage_time / ref.storage_time - 1.0
    exact = time_bandwidth(sim.t, sim.omega)
    print(f"bandwidth {got.bandwidth:.5f} vs {ref.bandwidth:.5f} rad/s ({100 * d_bw:+.3f} %), "
          f"storage {got.storage_time:.5f} vs {ref.storage_time:.5f} s ({100 * d_st:+.3f} %); "
          f"simulator's exact velocity: {exact.bandwidth:.5f} rad/s, {exact.storage_time:.5f} s")
    assert abs(d_bw) <= 0.02
    assert abs(d_st) <= 0.02


@pytest.mark.slow
def test_full_hd_frame(tmp_path):
    """The same checks on the full 1920×1080 frame (≈2 min to render on 2 cores)."""
    sim = tbexp.simulate("case2", 11.2, duration=DURATION, rate=240.0)
    path = tmp_path / "case2_11.2deg_1080p.mp4"
    truth = render_video(sim, path, scale_px_per_m=SCALE, resolution=(1920, 1080), noise=2.0, seed=12)
    rec = track_video(path, method="paper")
    rms = float(np.sqrt(np.mean(np.degrees(rec.theta - truth.theta) ** 2)))
    assert rms <= 0.02
    assert abs(rec.meta["scale_px_per_m"] / SCALE - 1.0) <= 0.01
    omega_ref, _ = velocity_acceleration(sim.t, sim.theta)
    ref = time_bandwidth(sim.t, omega_ref)
    got = time_bandwidth(rec.t, rec.omega)
    print(f"1080p: rms {rms:.5f} deg, scale {rec.meta['scale_px_per_m']:.2f} px/m, "
          f"bandwidth {100 * (got.bandwidth / ref.bandwidth - 1):+.3f} %, "
          f"storage {100 * (got.storage_time / ref.storage_time - 1):+.3f} %")
    assert abs(got.bandwidth / ref.bandwidth - 1.0) <= 0.02
    assert abs(got.storage_time / ref.storage_time - 1.0) <= 0.02
