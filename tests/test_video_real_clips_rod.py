"""The shared two-rod-pendulum clip end to end, no hints: the record (θ about the pivot from the rods).

The arcs are too flat for a circle fit (sagittae 0.5-1.6 px); the pivot comes from the rods'
lines (:mod:`tbexp.sources.video._rod_pivot`). tbexp's θ is compared with the independent
reference's ``theta_deg`` / ``theta2_deg`` in time by ``tools/real_clip_compare.py``.
Skipped where the folder (or the clip) is absent.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from helpers import real_clips_dir

CLIPS = real_clips_dir() or Path("/nonexistent/real-clips")
CLIP = CLIPS / "two-rod-pendulums-iphone-30fps.mov"
SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "real_clip_compare.py"

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not CLIP.exists(), reason=f"{CLIP} is absent")]


def _compare(**options):
    spec = importlib.util.spec_from_file_location("real_clips_accuracy", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.compare(str(CLIP), frame_count_tolerance=1000, **options)


def _recorded_accurately(r, bob):
    assert "record_error" not in r, r.get("record_error")
    assert r["bob"] == bob and r["pivot_method"] == "rod_lines"
    # the reference's angle is measured in the frame: it carries the camera's roll (0.4° peak to peak here)
    assert r["corr_theta_tbexp_frame"] >= 0.998
    assert abs(r["period_tbexp_error"]) <= 0.01


def test_the_right_rod_pendulum_is_recorded_end_to_end_with_its_pivot_from_the_rod():
    r = _compare()
    _recorded_accurately(r, "x")
    assert r["corr_theta_tbexp"] >= 0.998  # the scene's angle too


def test_the_left_rod_pendulum_is_recorded_end_to_end_when_asked():
    _recorded_accurately(_compare(bob=2), "x2")
