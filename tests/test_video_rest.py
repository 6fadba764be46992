"""The rest point of a swing without a settled end: its centre only if the swing is symmetric.

The paper's pendulum meets a barrier (and magnets) on one side: its swing is asymmetric, and
the centre of the swing is not the rest point. At a low frame rate, or where the magnets slow
the bob before the barrier, no frame shows the impact, so the impacts alone do not tell. A
symmetric swing spends half of each period on either side of its centre, and the centre stays
put as the swing decays; a swing against a barrier holds one turning point while the other
decays, so its centre follows the amplitude.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import tbexp
from tbexp.sources import render_video, track_video
from tbexp.sources.render import BALLS
from tbexp.sources.video.geometry import rest_angle

RATE = 30.0
T = np.arange(0.0, 12.0, 1.0 / RATE)
W = 2 * math.pi / 2.2


def test_a_decaying_symmetric_swing_rests_at_its_centre():
    theta = 0.004 + 0.15 * (1 - 0.03 * T) * np.sin(W * T + 0.3)
    rest, method = rest_angle(theta, RATE)
    assert method == "swing symmetry"
    assert rest == pytest.approx(0.004, abs=2e-4)


def test_a_swing_whose_centre_follows_its_decay_rests_at_the_vertical():
    # one turning point held (a barrier met gently: no impact in any frame), the other decaying
    s = np.sin(W * T + 0.3)
    theta = np.where(s > 0, 0.15 * np.exp(-0.08 * T) * s, 0.025 * s)
    rest, method = rest_angle(theta, RATE)
    assert rest == 0.0 and method.startswith("vertical") and "asymmetric" in method


def test_a_swing_slower_on_one_side_rests_at_the_vertical():
    # the same amplitude on both sides, but 65 % of each period on the positive side
    period = 2.2
    phase = (T / period) % 1.0
    up = phase < 0.65
    theta = np.where(up, 0.1 * np.sin(np.pi * phase / 0.65), -0.1 * np.sin(np.pi * (phase - 0.65) / 0.35))
    rest, method = rest_angle(theta, RATE)
    assert rest == 0.0 and "asymmetric" in method


def test_case3_at_25fps_is_measured_from_the_vertical(tmp_path):
    """Case 3 (barrier and magnets) at 25 fps: no frame shows the impacts, the swing is one-sided."""
    sim = tbexp.simulate("case3", 12.0, duration=8.0, rate=960.0)
    path = tmp_path / "case3.avi"
    render_video(sim, path, fps=25.0, codec="MJPG", resolution=(640, 360), scale_px_per_m=550.0,
                 background="wall", seed=6, **BALLS["red"])
    rec = track_video(path, length=1.168)
    truth = CubicSpline(sim.t, sim.theta)(rec.t)
    rms = math.degrees(float(np.sqrt(np.mean((rec.theta - truth) ** 2))))
    assert rec.meta["rest_method"].startswith("vertical")
    assert rms <= 0.1
