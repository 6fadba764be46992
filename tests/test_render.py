"""The synthetic-video renderer."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import tbexp
from tbexp.record import Record
from tbexp.sources import probe_video, render_video
from tbexp.sources.calibration import detect_ball, find_dark_blob, measure_ball


def _frames(path):
    cap = cv2.VideoCapture(str(path))
    while True:
        ok, f = cap.read()
        if not ok:
            break
        yield cv2.cvtColor(f, cv2.COLOR_BGR2GRAY)
    cap.release()


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    sim = tbexp.simulate("case2", 1.2, duration=1.0, rate=240.0)
    path = tmp_path_factory.mktemp("render") / "clip.mp4"
    return sim, render_video(sim, path, scale_px_per_m=3900.0, resolution=(480, 360), seed=3)


def test_header_and_truth(clip):
    sim, out = clip
    info = probe_video(out.path)
    assert (info.width, info.height, info.n_frames) == (480, 360, out.n_frames)
    assert info.fps == pytest.approx(240.0)
    assert out.n_frames == len(sim.t)
    L, s = 1.168, 3900.0
    assert out.pivot_px == pytest.approx((out.rest_px[0], out.rest_px[1] - L * s))
    np.testing.assert_allclose(out.x_px, out.rest_px[0] + s * L * np.sin(sim.theta), atol=1e-6)
    np.testing.assert_allclose(out.y_px, out.pivot_px[1] + s * L * np.cos(sim.theta), atol=1e-6)


def test_ball_and_point_at_the_right_place_and_size(clip):
    _, out = clip
    g = next(iter(_frames(out.path)))
    centre, r0 = detect_ball(g)
    fit = measure_ball(g, centre, r0)
    assert fit.radius == pytest.approx(0.0254 * 3900.0, abs=0.1)
    assert (fit.cx, fit.cy) == pytest.approx((out.x_px[0], out.y_px[0]), abs=0.1)
    px, py = find_dark_blob(g, (fit.cx, fit.cy), fit.radius)
    assert (px, py) == pytest.approx((out.x_px[0], out.y_px[0]), abs=0.3)


def test_sensor_noise_level(tmp_path):
    rec = Record(np.arange(10) / 240.0, np.zeros(10), np.zeros(10), np.zeros(10), meta={"rate": 240.0})
    a = render_video(rec, tmp_path / "a.avi", codec="MJPG", scale_px_per_m=3900.0, resolution=(320, 240),
                     background=100.0, noise=0.0, seed=1)
    b = render_video(rec, tmp_path / "b.avi", codec="MJPG", scale_px_per_m=3900.0, resolution=(320, 240),
                     background=100.0, noise=4.0, seed=1)
    fa, fb = next(iter(_frames(a.path))), next(iter(_frames(b.path)))
    corner_a, corner_b = fa[:40, :40].astype(float), fb[:40, :40].astype(float)
    assert corner_a.std() < 1.0
    assert 2.0 < corner_b.std() < 5.0  # the codec smooths part of the noise away


def test_other_frame_rate_interpolates(tmp_path):
    sim = tbexp.simulate("case1", 1.0, duration=1.0, rate=240.0)
    out = render_video(sim, tmp_path / "r.mp4", fps=100.0, scale_px_per_m=3900.0, resolution=(480, 360))
    assert out.n_frames == 101 and probe_video(out.path).fps == pytest.approx(100.0)
    np.testing.assert_allclose(out.theta, np.interp(out.t, sim.t, sim.theta))


def test_motion_blur_smears_the_point(tmp_path):
    t = np.arange(4) / 240.0
    theta = 0.5 * t  # 0.5 rad/s: 9.5 px per frame
    rec = Record(t, theta, 0 * t + 0.5, 0 * t, meta={"rate": 240.0})
    kw = {"scale_px_per_m": 3900.0, "resolution": (480, 360), "rest_px": (240.0, 200.0), "noise": 0.0, "codec": "MJPG"}
    sharp = list(_frames(render_video(rec, tmp_path / "s.avi", exposure=0.0, **kw).path))[2]
    blur = list(_frames(render_video(rec, tmp_path / "b.avi", exposure=1.0, **kw).path))[2]

    def spread(img):  # horizontal spread (px) of the point's darkness
        reg = img[170:230, 200:300].astype(float)
        w = np.clip(np.percentile(reg, 95) - reg, 0, None).sum(axis=0)
        x = np.arange(w.size)
        m = (w * x).sum() / w.sum()
        return np.sqrt((w * (x - m) ** 2).sum() / w.sum())

    # a 9.5 px smear adds 9.5²/12 to the variance of the point's profile
    assert spread(blur) ** 2 - spread(sharp) ** 2 == pytest.approx(9.5**2 / 12, rel=0.35)


def test_the_knobs_are_one_settings_dataclass_and_a_misspelt_one_is_named(tmp_path):
    from tbexp.sources import RenderSettings

    sim = tbexp.simulate("case2", 1.2, duration=0.2, rate=240.0)
    by_name = render_video(sim, tmp_path / "a.avi", codec="MJPG", resolution=(160, 120), seed=4, noise=1.0)
    settings = RenderSettings(codec="MJPG", resolution=(160, 120), seed=4)
    both = render_video(sim, tmp_path / "b.avi", settings, noise=1.0)  # a knob given by name goes over the settings
    assert (tmp_path / "a.avi").read_bytes() == (tmp_path / "b.avi").read_bytes()
    assert both.rest_px == by_name.rest_px and both.n_frames == by_name.n_frames
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'nosie' \(did you mean 'noise'\?\)"):
        render_video(sim, tmp_path / "c.avi", nosie=1.0)
