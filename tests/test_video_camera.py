"""A camera that pans slowly over a soft background is measured and followed.

The clip is drawn with OpenCV (a disc swinging on a circle in front of a blurred texture,
which pans 0.5 px a frame) and written/decoded by OpenCV (MJPG). Frame differencing sees
little of such a pan; the background's tracked corners see all of it, and the bob is then
tracked in the scene's px.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tbexp.sources import track_video
from tbexp.sources.render import make_background
from tbexp.sources.video.camera import camera_motion

W, H, FPS = 480, 270, 60.0


def _clip(path, pan_px_per_frame, n=240):
    base = cv2.GaussianBlur(make_background((W + 200, H + 40), "texture", seed=3).astype(np.float32), (0, 0), 3)
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (W, H))
    for k in range(n):
        dx = pan_px_per_frame * k
        m = np.float32([[1, 0, -dx], [0, 1, 0]])
        img = cv2.warpAffine(base, m, (W + 200, H + 40), flags=cv2.INTER_LINEAR)[20 : 20 + H, :W].copy()
        th = 0.12 * np.cos(2 * np.pi * k / FPS / 2.0)
        x, y = 240.0 + 800.0 * np.sin(th) - dx, -600.0 + 800.0 * np.cos(th)
        cv2.circle(img, (int(round(x * 16)), int(round(y * 16))), 12 * 16, 235.0, -1, cv2.LINE_AA, shift=4)
        wr.write(cv2.cvtColor(np.clip(img, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR))
    wr.release()
    return path


def _gray(path):
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            return out
        out.append(cv2.cvtColor(f, cv2.COLOR_BGR2GRAY))


def test_camera_motion_measures_a_slow_pan(tmp_path):
    m = camera_motion(_gray(_clip(tmp_path / "pan.avi", 0.5)))
    assert m.n_features >= 12
    assert m.dx == pytest.approx(-0.5 * 239, abs=3.0) and abs(m.dy) < 1.0


def test_camera_motion_of_a_fixed_camera_is_below_a_pixel(tmp_path):
    m = camera_motion(_gray(_clip(tmp_path / "tripod.avi", 0.0)))
    assert m.n_features >= 12 and m.shift < 1.0


def test_a_slowly_panning_camera_is_followed(tmp_path):
    """The pan (0.5 px a frame, 120 px in all) is measured and taken out: the angle is the drawn one."""
    path = _clip(tmp_path / "pan.avi", 0.5)
    rec = track_video(path)
    assert rec.meta["quality"]["camera_shift_px"] == pytest.approx(0.5 * 239, abs=2.0)
    assert np.degrees(np.ptp(rec.theta)) == pytest.approx(2 * np.degrees(0.12), rel=0.01)
    assert rec.meta["period"] == pytest.approx(2.0, rel=0.005)


def test_the_same_clip_from_a_fixed_camera_tracks(tmp_path):
    rec = track_video(_clip(tmp_path / "tripod.avi", 0.0))
    assert np.degrees(np.ptp(rec.theta)) == pytest.approx(2 * np.degrees(0.12), rel=0.03)
