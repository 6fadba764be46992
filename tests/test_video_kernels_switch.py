"""The one switch between the compiled video kernels and their plain references (``TBEXP_VIDEO_KERNELS``).

The switch is read once per process, so each setting runs in its own subprocess, on the same
rendered clip (H.264 written by PyAV, decoded by OpenCV): the tracks must agree to 0.01 px,
the tolerance of the kernels' own equivalence tests being far below it (1e-6 px).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from helpers import TBEXP, subprocess_env

import tbexp
from tbexp.sources import render_video

_TRACK = """
import json, sys
import numpy as np
from tbexp.sources import track_video
from tbexp.sources.video import _switch
rec = track_video(sys.argv[1], length=1.168)
np.savez(sys.argv[2], x=rec.meta["x_px"], y=rec.meta["y_px"], theta=rec.theta, t=rec.t)
print(json.dumps({"kernels": _switch.KERNELS, "pivot": list(map(float, rec.meta["pivot_px"]))}))
"""


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """6 s of Case 1 at 10°, 30 fps, 640×360, a textured background (the look, the silhouette and the match all run)."""
    sim = tbexp.simulate("case1", 10.0, duration=6.0, rate=480.0)
    path = tmp_path_factory.mktemp("switch") / "clip.mp4"
    render_video(sim, path, fps=30.0, codec="h264", crf=28, scale_px_per_m=700.0, resolution=(640, 360),
                 background="texture", seed=5)
    return path


def _track(clip, out, setting):
    run = subprocess.run([sys.executable, "-c", _TRACK, str(clip), str(out)], capture_output=True, text=True,
                         env=subprocess_env(TBEXP_VIDEO_KERNELS=setting), timeout=900)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1]), np.load(out)


def test_track_video_gives_the_same_track_with_plain_and_compiled_kernels(clip, tmp_path):
    info_c, compiled = _track(clip, tmp_path / "compiled.npz", "compiled")
    info_p, plain = _track(clip, tmp_path / "plain.npz", "plain")
    assert (info_c["kernels"], info_p["kernels"]) == ("compiled", "plain")
    assert len(compiled["x"]) == len(plain["x"]) == 181
    np.testing.assert_array_equal(compiled["t"], plain["t"])
    assert np.abs(compiled["x"] - plain["x"]).max() < 0.01
    assert np.abs(compiled["y"] - plain["y"]).max() < 0.01
    assert info_c["pivot"] == pytest.approx(info_p["pivot"], abs=0.01)
    assert np.abs(compiled["theta"] - plain["theta"]).max() < 1e-5  # rad: 0.01 px on an arm of ~800 px


def test_a_bad_kernels_setting_is_refused_in_one_line(clip):
    run = subprocess.run([*TBEXP, "track", str(clip)], capture_output=True, text=True,
                         env=subprocess_env(TBEXP_VIDEO_KERNELS="fast"), timeout=300)
    assert run.returncode != 0
    # one line, in the command's own error format ("error: ..." from tbexp track)
    (line,) = run.stderr.strip().splitlines()
    assert line.endswith("error: TBEXP_VIDEO_KERNELS='fast': expected one of compiled, plain")


def test_without_numba_the_plain_kernels_are_used_with_one_warning():
    code = """
import sys, warnings
sys.modules["numba"] = None  # numba cannot be imported
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import tbexp.sources.video
    from tbexp.sources.video import _kernels, _switch
print(_switch.KERNELS, _kernels.silhouette.__module__, _kernels.median_background.__module__)
print(sum("numba cannot be imported" in str(w.message) for w in caught))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=subprocess_env(), timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["plain", "tbexp.sources.video._reference", "tbexp.sources.video._reference", "1"]
