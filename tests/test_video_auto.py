"""``method="auto"`` on renders that look like real recordings (issue 12's acceptance numbers).

Every clip is written by the renderer (OpenCV's ``VideoWriter`` for mp4v/MJPG; PyAV's
libx264/libx265 for H.264/HEVC, variable frame timing and rotation metadata) and decoded
by OpenCV at test time; the numbers are against the renderer's truth (the simulated θ at
the frame times). The tracker gets no hints: only the pendulum length, as a study gives it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import tbexp
from tbexp.sources import render_video, track_video
from tbexp.sources.render import BALLS, jittered_times
from tbexp.sources.video import oscillation_period

pytest.importorskip("av", reason="H.264/HEVC, variable frame timing and rotation are written with PyAV")

L = 1.168


def _rms_deg(rec, sim) -> float:
    truth = CubicSpline(sim.t, sim.theta)(rec.t)
    return float(np.degrees(np.sqrt(np.mean((rec.theta - truth) ** 2))))


@pytest.fixture(scope="module")
def steel_240(tmp_path_factory):
    """240 fps, 960×540, a steel ball with a specular highlight on a textured background (Case 2)."""
    sim = tbexp.simulate("case2", 8.0, duration=3.0, rate=240.0)
    path = tmp_path_factory.mktemp("auto") / "steel.mp4"
    truth = render_video(sim, path, scale_px_per_m=1800.0, resolution=(960, 540), background="texture",
                         seed=3, **BALLS["steel"])
    return sim, truth, track_video(path, length=L)


def test_steel_ball_at_240fps_angle_rms_within_0p05_deg(steel_240):
    sim, truth, rec = steel_240
    rms = _rms_deg(rec, sim)
    print(f"steel 240 fps: rms {rms:.4f} deg, pivot {rec.meta['pivot_px']} vs {truth.pivot_px}")
    assert rms <= 0.05
    assert rec.meta["quality"]["interpolated_frames"] == 0


def test_pivot_and_arm_from_the_circle_fit(steel_240):
    _, truth, rec = steel_240
    assert truth.pivot_px[1] < 0  # above the frame
    assert rec.meta["quality"]["arc_method"] == "circle fit"
    assert rec.meta["arm_px"] == pytest.approx(L * 1800.0, rel=0.01)
    assert rec.meta["pivot_px"][0] == pytest.approx(truth.pivot_px[0], abs=5.0)
    assert rec.meta["scale_px_per_m"] == pytest.approx(1800.0, rel=0.01)
    assert rec.meta["scale_method"].startswith("arm length")


def test_impacts_on_the_barrier_make_the_rest_the_vertical(steel_240):
    _, _, rec = steel_240
    assert rec.meta["rest_method"].startswith("vertical")


def test_contact_sheet_is_a_png_in_the_figures(steel_240):
    import cv2

    _, _, rec = steel_240
    png = rec.meta["figures"]["video_track.png"]
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    assert img is not None and img.shape[0] > 300 and img.shape[1] > 600


@pytest.fixture(scope="module")
def red_30(tmp_path_factory):
    """30 fps, 640×360, a red ball in front of a white wall, pivot out of the frame, H.264 (a phone)."""
    sim = tbexp.simulate("case1", 10.0, duration=10.0, rate=960.0)
    path = tmp_path_factory.mktemp("auto") / "red.mp4"
    truth = render_video(sim, path, fps=30.0, codec="h264", crf=28, scale_px_per_m=700.0, resolution=(640, 360),
                         background="wall", seed=5, **BALLS["red"])
    return sim, truth, track_video(path, length=L)


def test_red_ball_at_30fps_tracks_every_frame(red_30):
    _, truth, rec = red_30
    assert truth.pivot_px[1] < 0
    assert rec.meta["n_frames"] == truth.n_frames
    assert rec.meta["quality"]["interpolated_frames"] == 0 and rec.meta["quality"]["gaps"] == []
    assert not rec.meta["quality"]["variable_frame_rate"]


def test_red_ball_at_30fps_angle_rms_within_0p3_deg(red_30):
    sim, _, rec = red_30
    rms = _rms_deg(rec, sim)
    print(f"red 30 fps h264: rms {rms:.4f} deg")
    assert rms <= 0.3


def test_red_ball_at_30fps_period_within_half_a_percent(red_30):
    sim, _, rec = red_30
    keep = sim.t <= rec.t[-1]
    p_true, n = oscillation_period(sim.t[keep], sim.theta[keep])
    assert n >= 3
    print(f"period {rec.meta['period']:.5f} s vs {p_true:.5f} s")
    assert rec.meta["period"] == pytest.approx(p_true, rel=0.005)


def test_variable_frame_rate_is_resampled_onto_a_uniform_grid(tmp_path):
    sim = tbexp.simulate("case1", 8.0, duration=6.0, rate=960.0)
    times = jittered_times(6.0, 60.0, 0.2, seed=1)
    path = tmp_path / "vfr.mp4"
    render_video(sim, path, fps=60.0, frame_times=times, codec="h264", scale_px_per_m=700.0,
                 resolution=(640, 360), background="wall", seed=6, **BALLS["red"])
    rec = track_video(path, length=L)
    q = rec.meta["quality"]
    assert q["variable_frame_rate"] and q["resampled"] and q["frame_interval_jitter"] > 0.15
    np.testing.assert_allclose(np.diff(rec.t), 1.0 / rec.rate, rtol=1e-9)
    np.testing.assert_allclose(rec.meta["t_frames"], times[: rec.meta["n_frames"]], atol=2e-4)
    rms = _rms_deg(rec, sim)
    print(f"VFR +-20 %: rms {rms:.4f} deg on the uniform grid")
    assert rms <= 0.1


def test_flicker_leaves_no_line_in_the_spectrum_of_theta(tmp_path):
    """120 Hz ±10 % flicker at 240 fps is the Nyquist line: θ's error must not show it.

    The noise floor is the error spectrum next to the line (90–118 Hz). The clip is MJPEG
    (intra-frame, as lab cameras record 240 fps): inter-frame encoders (mp4v, H.264)
    respond to the alternating brightness with their own alternating artefacts, a line of
    ~1e-4° that no tracker can remove (docs/video.md, "Limits").
    """
    sim = tbexp.simulate("case1", 6.0, duration=4.0, rate=240.0)
    path = tmp_path / "flicker.avi"
    render_video(sim, path, flicker=(0.1, 120.0), exposure=0.25, scale_px_per_m=1200.0, resolution=(640, 360),
                 background="texture", codec="MJPG", seed=7, **BALLS["steel"])
    rec = track_video(path, length=L)
    b = rec.meta["quality"]["flicker"]
    assert b > 0.03  # the clip does flicker (relative std of the frame brightness)
    err = rec.theta - np.interp(rec.t, sim.t, sim.theta)
    err = err - np.polyval(np.polyfit(rec.t, err, 3), rec.t)
    spec = np.abs(np.fft.rfft(err * np.hanning(err.size))) ** 2
    f = np.fft.rfftfreq(err.size, 1.0 / rec.rate)
    floor = float(np.median(spec[(f > 90) & (f < 118)]))
    line = float(spec[f >= 119.5].max())
    print(f"flicker {100 * b:.1f} %: 120 Hz bin / noise floor = {line / floor:.2f}")
    assert line < 10 * floor
    assert _rms_deg(rec, sim) <= 0.05


def test_rotation_metadata_is_honoured(tmp_path):
    sim = tbexp.simulate("case1", 8.0, duration=5.0, rate=240.0)
    path = tmp_path / "portrait.mp4"
    truth = render_video(sim, path, fps=60.0, rotation=90, codec="h264", scale_px_per_m=700.0,
                         resolution=(640, 360), background="wall", seed=8, **BALLS["red"])
    rec = track_video(path, length=L)
    assert rec.meta["quality"]["rotation"] == 90 and rec.meta["resolution"] == (640, 360)
    assert rec.meta["pivot_px"][0] == pytest.approx(truth.pivot_px[0], abs=5.0)
    assert _rms_deg(rec, sim) <= 0.1


@pytest.mark.parametrize("codec, name", [("hevc", "clip.mp4"), ("MJPG", "clip.avi")])
def test_hevc_and_mjpeg_are_decoded_and_tracked(tmp_path, codec, name):
    sim = tbexp.simulate("case1", 8.0, duration=5.0, rate=240.0)
    render_video(sim, tmp_path / name, fps=30.0, codec=codec, scale_px_per_m=700.0, resolution=(640, 360),
                 background="wall", seed=9, **BALLS["red"])
    rec = track_video(tmp_path / name, length=L)
    assert _rms_deg(rec, sim) <= 0.3


def test_partial_occlusion_by_a_magnet_is_bridged(tmp_path):
    sim = tbexp.simulate("case1", 8.0, duration=5.0, rate=240.0)
    path = tmp_path / "occluded.mp4"
    probe = render_video(sim, tmp_path / "probe.avi", fps=1.0, scale_px_per_m=700.0, resolution=(640, 360),
                         codec="MJPG", **BALLS["red"])
    r = 0.5 * 0.0508 * 700.0
    x, y = probe.rest_px
    block = (x - 3 * r, y + 0.3 * r, x + 3 * r, y + 3 * r, 40.0)  # hides the lower third of the ball at the bottom
    render_video(sim, path, fps=60.0, scale_px_per_m=700.0, resolution=(640, 360), background="wall",
                 occluders=(block,), seed=10, **BALLS["red"])
    rec = track_video(path, length=L)
    q = rec.meta["quality"]
    assert q["min_confidence"] < 0.9  # the occlusion is seen...
    rms = _rms_deg(rec, sim)
    print(f"occlusion: rms {rms:.4f} deg, min confidence {q['min_confidence']:.2f}")
    assert rms <= 0.3  # ...and bridged (the phone criterion)


def test_overlay_video_and_sheet_from_the_command_line(tmp_path, capsys):
    import cv2

    from tbexp.cli.commands.video import main

    sim = tbexp.simulate("case1", 8.0, duration=5.0, rate=240.0)
    clip = tmp_path / "clip.mp4"
    truth = render_video(sim, clip, fps=30.0, scale_px_per_m=700.0, resolution=(640, 360), background="wall",
                         seed=11, **BALLS["red"])
    assert main(["track", str(clip), "--length", "1.168", "--overlay", str(tmp_path / "o.mp4"),
                 "--sheet", str(tmp_path / "s.png")]) == 0
    out = capsys.readouterr().out
    assert "pivot" in out and "variable frame rate: no" in out
    cap = cv2.VideoCapture(str(tmp_path / "o.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == truth.n_frames
    cap.release()
    assert cv2.imread(str(tmp_path / "s.png")) is not None


def test_paper_method_is_still_selectable_by_its_old_names(tmp_path):
    sim = tbexp.simulate("case1", 1.0, duration=0.5, rate=240.0)
    path = tmp_path / "p.mp4"
    truth = render_video(sim, path, scale_px_per_m=3900.0, resolution=(480, 360), seed=12)
    a = track_video(path, method="paper", scale_px_per_m=3900.0, rest_px=truth.rest_px)
    b = track_video(path, method="centroid", scale_px_per_m=3900.0, rest_px=truth.rest_px)
    np.testing.assert_array_equal(a.theta, b.theta)
    assert math.isclose(a.rate, 240.0)
