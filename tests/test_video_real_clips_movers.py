"""The shared real clips with several movers or a moving camera, with no hints (skipped where the folder is absent).

Each track is compared with the clip's independent reference track in time (interpolated
onto its timestamps), by ``tools/real_clip_compare.py``: correlation of the horizontal
position (and of the angle about the reference's per-frame pivot) and the period.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from helpers import real_clips_dir

CLIPS = real_clips_dir() or Path("/nonexistent/real-clips")
SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "real_clip_compare.py"

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not CLIPS.is_dir(), reason=f"{CLIPS} is absent")]


def _compare(name, **options):
    if not (CLIPS / name).exists():
        pytest.skip(f"{name} is absent")
    spec = importlib.util.spec_from_file_location("real_clips_accuracy", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.compare(str(CLIPS / name), frame_count_tolerance=1000, **options)


def _accurate(r, bob):
    assert r["bob"] == bob
    assert r["corr_x"] >= 0.998 and r["corr_theta_ref_pivot"] >= 0.998
    assert abs(r["period_error"]) <= 0.01


def test_the_steel_ball_beside_a_hand_is_tracked_without_hints():
    _accurate(_compare("steel-ball-green-backdrop-25fps.mp4"), "x")


def test_of_two_rod_pendulums_one_is_tracked_by_default_and_the_camera_followed():
    r = _compare("two-rod-pendulums-iphone-30fps.mov")
    _accurate(r, "x")
    assert 6.0 <= r["camera_shift_px"] <= 11.0  # the reference's pivots drift by up to 9 px
    assert r["corr_theta_scene"] >= 0.998


def test_the_other_rod_pendulum_is_tracked_when_asked():
    _accurate(_compare("two-rod-pendulums-iphone-30fps.mov", bob=2), "x2")
