"""Sanity checks on measured records (frame rate vs the model, unsettled records) and dataset layout errors."""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.model.cases import case_model, load_case
from tbexp.sources import DatasetError, FrameRateError, SourceError, discover
from tbexp.sources.sanity import check_measured, observed_period


@pytest.fixture(scope="module")
def case2():
    return case_model(load_case("case2"))


def test_observed_period_of_a_decaying_swing():
    t = np.arange(0, 30, 1 / 240)
    th = 0.1 * np.exp(-t / 9) * np.cos(2.8 * t) + 0.01
    assert observed_period(t, th)[0] == pytest.approx(2 * np.pi / 2.8, rel=1e-3)


def test_a_clip_at_the_right_rate_passes_and_reports_its_numbers(case2):
    rec = tbexp.simulate("case2", 11.2, duration=60.0, settle=2.0)
    rep = check_measured(rec, case2)
    assert rep.ratio_to_expected == pytest.approx(1.0, abs=0.01)
    assert rep.ratio_to_omega0 > 1.5  # impacts on the barrier make Case 2 swing faster than ω0
    assert rep.settled and rep.bandwidth_bias == 0.0
    info = rep.info()
    assert all(isinstance(v, float) for v in info.values())


def test_a_30fps_clip_declared_as_240fps_fails_with_the_ratio(case2):
    rec = tbexp.simulate("case2", 11.2, duration=60.0, settle=2.0)
    wrong = rec.replace(t=rec.t / 8.0)  # frames 8x closer in time than they were taken
    with pytest.raises(FrameRateError, match=r"frame rate wrong\? the pendulum swings at \d+\.\d× ω0") as exc:
        check_measured(wrong, case2, path="clip.mp4")
    assert "off by 8.0" in str(exc.value) and "clip.mp4" in str(exc.value)


def test_an_unsettled_record_warns_with_the_estimated_bias(case2):
    rec = tbexp.simulate("case2", 11.2, duration=8.0)
    with pytest.warns(UserWarning, match=r"ends before the motion settled.*biased by about [+-]\d+ %"):
        rep = check_measured(rec, case2, path="cut.mp4")
    assert not rep.settled and abs(rep.bandwidth_bias) > 0.1
    full = tbexp.simulate("case2", 11.2, duration=60.0, settle=2.0)
    got = tbexp.signal.time_bandwidth(rec.t, rec.omega).bandwidth / tbexp.signal.time_bandwidth(full.t, full.omega).bandwidth - 1
    assert rep.bandwidth_bias == pytest.approx(got, rel=0.05)
    with pytest.raises(SourceError, match="ends before the motion settled"):
        check_measured(rec, case2, unsettled="fail")


def _tree(root, files):
    for rel in files:
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"")


def test_dataset_layout_errors_list_what_was_skipped_and_why(tmp_path):
    _tree(tmp_path, ["case2/3.3_degrees/rep01.mp4", "case2/runs/11.2deg/rep01.mp4", "case2/5.1deg/day1/rep01.mp4",
                     "case2/rep09.mp4", "case2/1.5deg/notes.txt"])
    with pytest.raises(DatasetError) as exc:
        discover(tmp_path, "case2")
    msg = str(exc.value)
    assert "case2/3.3_degrees/: not an angle folder" in msg and "did you mean 3.3deg/?" in msg
    assert "case2/runs/: not an angle folder, but it holds angle folders (11.2deg" in msg and "one level too deep" in msg
    assert "case2/5.1deg/day1/: a folder inside an angle folder" in msg
    assert "case2/rep09.mp4: a recording outside an angle folder" in msg
    assert "case2/1.5deg/notes.txt: not a recording" in msg


def test_skipped_items_are_a_warning_when_recordings_are_found(tmp_path):
    _tree(tmp_path, ["case2/1.5deg/rep01.csv", "case2/3.3_degrees/rep01.mp4"])
    with pytest.warns(UserWarning, match="3.3_degrees/: not an angle folder"):
        entries = discover(tmp_path, "case2")
    assert [e.theta0_deg for e in entries] == [1.5]
