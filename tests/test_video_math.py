"""Pure tracking math (window location, circle fit, ball edge, geometry) and small clips."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import tbexp
from tbexp.cli.commands.video import main
from tbexp.record import Record
from tbexp.sources import read_csv_record, render_video, track_video
from tbexp.sources.calibration import (
    detect_ball,
    find_dark_blob,
    fit_arc_pivot,
    fit_circle,
    measure_ball,
    pivot_from_rest,
    pixel_to_angle,
)
from tbexp.sources.video import locate_point, smooth_window


def _disc(shape, cx, cy, r, inside, outside):
    yy, xx = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    cov = np.clip(r - np.hypot(xx - cx, yy - cy) + 0.5, 0, 1)
    return outside + (inside - outside) * cov


def test_centroid_is_sub_pixel_and_beats_the_quadratic_fit():
    rng = np.random.default_rng(0)
    errs = {"centroid": [], "quadratic": []}
    for _ in range(40):
        cx, cy = 29.5 + rng.uniform(-3, 3, size=2)
        win = _disc((60, 60), cx, cy, 11.7, 25.0, 230.0) + rng.normal(0, 2.0, (60, 60))
        sm = smooth_window(win, 2.0)
        for method in errs:
            loc = locate_point(sm, method=method)
            errs[method].append(math.hypot(loc.x - cx, loc.y - cy))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errs.items()}
    print("rms location error (px):", rms)
    assert rms["centroid"] < 0.05
    assert rms["centroid"] < rms["quadratic"] / 5


def test_locate_point_reports_no_point_and_border_contact():
    assert locate_point(np.full((60, 60), 200.0, np.float32)) is None
    win = _disc((60, 60), 2.0, 30.0, 8.0, 25.0, 230.0)
    assert locate_point(smooth_window(win, 2.0)).touches_border


def test_fit_circle_exact():
    a = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    cx, cy, r = fit_circle(3.0 + 7.5 * np.cos(a), -2.0 + 7.5 * np.sin(a))
    assert (cx, cy, r) == pytest.approx((3.0, -2.0, 7.5), abs=1e-9)


def test_measure_ball_sub_pixel_on_textured_background():
    rng = np.random.default_rng(1)
    bg = 60 + 60 * rng.random((300, 300))
    bg = cv2.GaussianBlur(bg, (0, 0), 5.0)
    img = _disc((300, 300), 151.3, 148.7, 99.06, 230.0, 0.0)
    cov = _disc((300, 300), 151.3, 148.7, 99.06, 1.0, 0.0)
    img = img + bg * (1 - cov) + rng.normal(0, 2.0, (300, 300))
    img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.8)
    centre, r0 = detect_ball(np.clip(img, 0, 255).astype(np.uint8))
    fit = measure_ball(img, centre, r0)
    assert fit.radius == pytest.approx(99.06, abs=0.05)
    assert (fit.cx, fit.cy) == pytest.approx((151.3, 148.7), abs=0.05)


def test_find_dark_blob():
    img = _disc((200, 200), 100, 100, 60, 230.0, 80.0)
    img = np.where(np.hypot(*np.mgrid[0:200, 0:200] - np.array([103.0, 97.0])[:, None, None]) < 8, 20.0, img)
    x, y = find_dark_blob(img.astype(np.uint8), (100, 100), 60)
    assert (x, y) == pytest.approx((97.0, 103.0), abs=0.3)


def test_exact_geometry_at_large_angles():
    L, s = 1.168, 3900.0
    rest = (500.0, 800.0)
    pivot = pivot_from_rest(rest, L, s)
    assert pivot == (500.0, 800.0 - L * s)
    theta = np.radians([-30.0, -5.0, 0.0, 11.2, 45.0])
    x = pivot[0] + L * s * np.sin(theta)
    y = pivot[1] + L * s * np.cos(theta)
    assert pixel_to_angle(x, y, pivot) == pytest.approx(theta, abs=1e-12)
    # the small-angle form x/(L s) would be off by 4.5 % at 30°
    assert abs((x[0] - rest[0]) / (L * s) - theta[0]) > 0.02


def test_fit_arc_pivot():
    R = 4555.2
    th = np.radians(np.linspace(-2, 11, 400))
    rng = np.random.default_rng(2)
    x = 300 + R * np.sin(th) + rng.normal(0, 0.02, th.size)
    y = -4200 + R * np.cos(th) + rng.normal(0, 0.02, th.size)
    px, py = fit_arc_pivot(x, y, R)
    assert px == pytest.approx(300, abs=0.05) and py == pytest.approx(-4200, abs=0.05)


def test_settled_end_gives_the_rest_point(tmp_path):
    """A small swing (flat arc) that comes to rest: the rest point is the settled end."""
    rate = 240.0
    t = np.arange(int(3.0 * rate)) / rate
    theta = np.radians(0.8) * np.cos(2.8247 * t) * np.clip(1 - t / 2.0, 0, None) ** 2 + np.radians(0.01)
    rec = Record(t, theta, 0 * t, 0 * t, meta={"rate": rate})
    path = tmp_path / "settle.mp4"
    truth = render_video(rec, path, scale_px_per_m=3900.0, resolution=(480, 360), rest_px=(240.0, 200.0), seed=7)
    out = track_video(path, method="paper")
    assert out.meta["rest_method"] == "settled end"
    # rests 0.01° off the vertical: the settled end is there, not at the true rest point
    x_end = truth.x_px[-1]
    assert out.meta["rest_px"][0] == pytest.approx(x_end, abs=0.1)
    assert out.meta["scale_px_per_m"] == pytest.approx(3900.0, rel=0.003)


def test_command_line_render_then_track(tmp_path, capsys):
    clip = tmp_path / "clip.mp4"
    out_csv = tmp_path / "clip.csv"
    assert main(["render", str(clip), "--case", "case1", "--theta0", "1.0", "--duration", "1.0",
                 "--resolution", "480x360"]) == 0
    assert main(["track", str(clip), "--method", "paper", "--scale", "3900", "--rest", "240,200", "--out", str(out_csv)]) == 0
    assert "240 Hz" in capsys.readouterr().out
    rec = read_csv_record(out_csv)
    assert len(rec.t) == 241
    assert main(["track", str(tmp_path / "missing.mp4")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_mirror_flips_the_sign(tmp_path):
    sim = tbexp.simulate("case1", 1.0, duration=0.5, rate=240.0)
    path = tmp_path / "m.mp4"
    truth = render_video(sim, path, scale_px_per_m=3900.0, resolution=(480, 360), mirror=True, seed=8)
    rec = track_video(path, method="paper", scale_px_per_m=3900.0, rest_px=truth.rest_px, mirror=True)
    assert np.degrees(np.sqrt(np.mean((rec.theta - truth.theta) ** 2))) < 0.01
