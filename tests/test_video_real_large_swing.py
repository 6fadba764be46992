"""Acceptance of issue #25 on the real large-swing clip: a rod pendulum released from horizontal (±90°), its pivot dot in frame.

The clip and its reference track are not in the repository: the folder is
``$TBEXP_REAL_CLIPS`` (default ``/work/shared/real-clips``); the test skips when it is absent.
The tracker gets no hints; its angle is compared with the reference's ``theta_deg`` in time
(the record's time from its first frame, placed at that frame's reference timestamp, and
interpolated onto the reference's timestamps), its period with ``period_s``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import real_clips_dir

CLIPS = real_clips_dir() or Path("/nonexistent/real-clips")
CLIP = CLIPS / "animation-100fps-large-swing.mp4"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not (CLIP.exists() and CLIP.with_suffix(".truth.npz").exists()),
                       reason=f"the real clips are not here ({CLIPS})"),
]


def large_swing_accuracy(path: Path = CLIP) -> dict:
    """The track's angle and period against the reference: correlation, rms (deg), period (s) and its relative error."""
    from tbexp.sources.video import track_video

    ref = np.load(path.with_suffix(".truth.npz"))
    rec = track_video(path, figures=False)
    first = int(rec.meta["quality"]["first_frame"])
    t = np.asarray(rec.t) + float(ref["t"][first])
    th = np.degrees(np.asarray(rec.theta))
    rt, rth = np.asarray(ref["t"], float), np.asarray(ref["theta_deg"], float)
    inside = (rt >= t[0]) & (rt <= t[-1]) & np.isfinite(rth)
    ti = np.interp(rt[inside], t, th)
    return {
        "corr": float(np.corrcoef(ti, rth[inside])[0, 1]),
        "rms_deg": float(np.sqrt(np.mean((ti - rth[inside]) ** 2))),
        "period_s": float(rec.meta["period"]),
        "period_ref_s": float(ref["period_s"]),
        "period_error": float(rec.meta["period"]) / float(ref["period_s"]) - 1.0,
        "full_rotations": int(rec.meta["quality"]["full_rotations"]),
        "interpolated_frames": int(rec.meta["quality"]["interpolated_frames"]),
    }


def test_large_swing_rod_clip_matches_the_reference_angle_and_period():
    got = large_swing_accuracy()
    assert got["interpolated_frames"] == 0, got
    assert got["full_rotations"] == 0, got
    assert got["corr"] >= 0.998, got
    assert abs(got["period_error"]) < 0.01, got
    assert got["rms_deg"] < 0.2, got  # measured 0.056°


if __name__ == "__main__":  # python tests/test_video_real_large_swing.py: the numbers
    print(large_swing_accuracy())
