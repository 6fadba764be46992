"""``tbexp track`` prints its report, not OpenCV's backend chatter about the raw Y plane."""

from __future__ import annotations

import subprocess

from helpers import TBEXP, subprocess_env

import tbexp
from tbexp.sources import render_video


def test_track_prints_no_opencv_warning_about_the_luma_plane(tmp_path):
    sim = tbexp.simulate("case1", 10.0, duration=4.0, rate=240.0)
    clip = tmp_path / "wall.mp4"
    render_video(sim, clip, fps=30.0, resolution=(480, 270), scale_px_per_m=400.0, background="wall", seed=5)
    env = subprocess_env()
    env.pop("OPENCV_LOG_LEVEL", None)
    out = subprocess.run([*TBEXP, "track", str(clip)], capture_output=True, text=True,
                         env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "120 frames at 30 Hz" in out.stdout
    assert "WARN" not in out.stderr and "unsupported picture format" not in out.stderr
