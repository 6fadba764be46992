"""The pivot from the rod when the arc is too flat to fit (issue #25: two rod pendulums, a small swing).

Two clock-like rod pendulums are drawn with plain OpenCV (thin dark rods from pivot marks in
view to dark discs, swinging by 3° and 4° on a 200 px arm: the arcs' sagittae are 0.3 and
0.5 px) in front of the renderer's textured background, seen by a slowly drifting camera,
written and decoded by OpenCV (MJPG). The truth is the drawn angle.
"""

from __future__ import annotations

import math
import warnings

import cv2
import numpy as np
import pytest

from tbexp.sources import CalibrationError, track_video
from tbexp.sources.render import make_background
from tbexp.sources.video.api import record_from_track
from tbexp.sources.video.track import track_auto

W, H, FPS, N = 480, 270, 30.0, 240
ARM, R_BOB = 200.0, 16.0
#: (pivot x, pivot y, amplitude (rad), period (s), phase) in the scene's px; the right one swings wider
RIGHT = (320.0, 30.0, math.radians(4.0), 1.15, 0.3)
LEFT = (170.0, 34.0, math.radians(3.0), 1.30, 1.9)


def _drift(k):
    return 8.0 * math.sin(math.pi * k / N), 3.0 * (1 - math.cos(math.pi * k / N))


def _theta(p, t):
    return p[2] * np.cos(2 * np.pi * np.asarray(t) / p[3] + p[4])


def _write(path, pendulums, rods=True):
    base = cv2.GaussianBlur(make_background((W + 120, H + 120), "texture", seed=3).astype(np.float32), (0, 0), 1.0)
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    s = 16.0  # cv2's sub-pixel drawing (shift=4)
    for k in range(N):
        dx, dy = _drift(k)
        img = cv2.warpAffine(base, np.float32([[1, 0, -60 - dx], [0, 1, -60 - dy]]), (W, H), flags=cv2.INTER_LINEAR)
        for p in pendulums:
            th = float(_theta(p, k / FPS))
            px, py = p[0] - dx, p[1] - dy
            bx, by = px + ARM * math.sin(th), py + ARM * math.cos(th)
            cv2.rectangle(img, (int(px - 9), int(py - 9)), (int(px + 9), int(py + 9)), 60.0, -1)  # the pivot's mark
            if rods:
                cv2.line(img, (round(px * s), round(py * s)), (round(bx * s), round(by * s)), 35.0, 2, cv2.LINE_AA, 4)
            cv2.circle(img, (round(bx * s), round(by * s)), round(R_BOB * s), 20.0, -1, cv2.LINE_AA, 4)
        wr.write(cv2.cvtColor(np.clip(img, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR))
    wr.release()
    return str(path)


@pytest.fixture(scope="module")
def rod_pendulums(tmp_path_factory):
    return _write(tmp_path_factory.mktemp("rod") / "two_rods.avi", [LEFT, RIGHT])


def _accuracy(rec, p):
    t = rec.t - rec.t[0] + rec.meta["t_frames"][0]
    truth = _theta(p, t)
    sign = 1.0 if np.corrcoef(rec.theta, truth)[0, 1] > 0 else -1.0
    rms = float(np.sqrt(np.mean((sign * rec.theta - truth) ** 2)))
    return rms, rec.meta["period"] / p[3] - 1.0


def test_a_flat_arc_gets_its_pivot_from_the_rod_and_the_angle_follows_the_drawn_one(rod_pendulums):
    rec = track_video(rod_pendulums, figures=False)
    q = rec.meta["quality"]
    assert q["arc_method"] == "rod lines" and q["camera_followed"]
    # the scene's pivot: the drawn one, where the camera put it in the first frame
    assert rec.meta["pivot_px"] == pytest.approx((RIGHT[0], RIGHT[1]), abs=2.5)
    rms, period_error = _accuracy(rec, RIGHT)
    assert rms < math.radians(0.12)  # of a ±4° swing
    assert abs(period_error) < 0.002


def test_the_other_rod_pendulum_gets_its_pivot_from_its_rod(rod_pendulums):
    rec = record_from_track(track_auto(rod_pendulums, bob=2), figures=False)
    assert rec.meta["quality"]["arc_method"] == "rod lines"
    assert rec.meta["pivot_px"] == pytest.approx((LEFT[0], LEFT[1]), abs=2.5)
    rms, period_error = _accuracy(rec, LEFT)
    assert rms < math.radians(0.12)  # of a ±3° swing
    assert abs(period_error) < 0.002


def test_without_a_camera_roll_the_angle_in_the_frame_is_the_scenes(rod_pendulums):
    rec = track_video(rod_pendulums, figures=False)
    assert rec.meta["quality"]["camera_roll_deg"] < 0.1  # the drawn camera only translates (the estimate: 0.05°)
    rms = float(np.sqrt(np.mean((rec.meta["theta_frame"] - rec.theta) ** 2)))
    print(f"frame vs scene: {math.degrees(rms):.4f} deg rms")
    assert rms < math.radians(0.02)


def test_a_short_arc_with_a_rod_takes_its_pivot_from_the_rod_without_a_warning(tmp_path):
    """A 9° swing on the 200 px arm: the circle fits (sagitta 2.5 px) but is short; the rod fixes the pivot."""
    wide = (RIGHT[0], RIGHT[1], math.radians(9.0), RIGHT[3], RIGHT[4])
    path = _write(tmp_path / "short_arc.avi", [wide])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the short arc's warning would fail here
        rec = track_video(path, figures=False)
    assert rec.meta["quality"]["arc_method"] == "rod lines"
    assert rec.meta["pivot_px"] == pytest.approx((wide[0], wide[1]), abs=2.5)
    rms, period_error = _accuracy(rec, wide)
    assert rms < math.radians(0.12)
    assert abs(period_error) < 0.002


def test_a_flat_arc_without_a_rod_is_one_line_saying_so(tmp_path):
    path = _write(tmp_path / "no_rod.avi", [RIGHT], rods=False)
    with pytest.raises(CalibrationError) as e:
        track_video(path, figures=False)
    msg = str(e.value)
    assert "too flat" in msg and "no rod line shows the pivot" in msg and "\n" not in msg
