"""``tbexp track FOLDER --report report.csv`` and ``tools/real_clips_accuracy.py``: every clip of a folder, one row each."""

from __future__ import annotations

import csv
import fractions
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import real_clips_dir
from test_video_containers import FPS, _cut, _encode, _faststart, rendered  # noqa: F401 - the module's fixture

from tbexp.cli.commands.video import REPORT_COLUMNS
from tbexp.cli.commands.video import main as video_main

av = pytest.importorskip("av")

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("real_clips_accuracy", ROOT / "tools" / "real_clips_accuracy.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["real_clips_accuracy"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def folder(tmp_path_factory, rendered):  # noqa: F811 - the fixture imported above
    """Three clips: a plain one, 25p carried in 50p, and one cut at 30 % (refused)."""
    frames, period = rendered
    d = tmp_path_factory.mktemp("folder")
    tb = fractions.Fraction(1, 12800)
    _encode(frames, d / "a_plain.mp4", np.arange(len(frames)) * 512, tb)
    _encode(frames, d / "b_doubled.mp4", np.arange(2 * len(frames)) * 256, tb, rate=2 * FPS, repeat=2)
    full = _faststart(frames, tmp_path_factory.mktemp("src") / "full.mp4")
    _cut(full, d / "c_cut.mp4", int(0.3 * len(frames)))
    (d / "notes.txt").write_text("not a clip\n")
    return d, frames, period


def test_the_folder_report_has_one_row_per_clip_and_a_failing_clip_does_not_stop_the_others(folder, tmp_path, capsys):
    d, frames, period = folder
    out = tmp_path / "report.csv"
    assert video_main(["track", str(d), "--report", str(out)]) == 1  # one clip failed
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == REPORT_COLUMNS
    assert [r["file"] for r in rows] == ["a_plain.mp4", "b_doubled.mp4", "c_cut.mp4"]
    plain, doubled, cut = rows
    assert plain["status"] == doubled["status"] == "tracked"
    assert plain["error"] == doubled["error"] == ""
    for r in (plain, doubled):
        assert float(r["period_s"]) == pytest.approx(period, rel=0.005)
        assert float(r["fps"]) == pytest.approx(FPS)
        assert 0.5 < float(r["confidence_median"]) <= 1.0
    assert int(plain["frames"]) == int(plain["frames_header"]) == len(frames) and plain["container"] == ""
    assert float(doubled["fps_header"]) == pytest.approx(2 * FPS)
    assert int(doubled["frames"]) == len(frames) and int(doubled["frames_header"]) == 2 * len(frames)
    assert doubled["container"].startswith("repeated frames: every new frame is carried 2 times")
    assert cut["status"] == "failed" and cut["error"].startswith("truncated video: decoding stopped after")
    assert "c_cut.mp4" in cut["error"] and "frame " in cut["error"] and cut["period_s"] == ""
    printed = capsys.readouterr().out
    assert "2 of 3 clips tracked, 1 failed" in printed


def test_a_folder_whose_clips_all_track_exits_zero(folder, tmp_path):
    d, frames, _ = folder
    good = tmp_path / "good"
    good.mkdir()
    (good / "a_plain.mp4").write_bytes((d / "a_plain.mp4").read_bytes())
    out = tmp_path / "report.csv"
    assert video_main(["track", str(good), "--report", str(out)]) == 0
    with open(out, newline="") as fh:
        assert [r["status"] for r in csv.DictReader(fh)] == ["tracked"]


def _truth(path, frames, truth_xy, t, theta_deg, period):
    np.savez(path, x=truth_xy[0], y=truth_xy[1], frame=np.arange(len(frames)), t=t, fps=float(FPS),
             fps_container=float(FPS), pivot_x=np.nan, pivot_y=np.nan, theta_deg=theta_deg,
             period_frames=period * FPS, period_s=period, method="rendered")


@pytest.fixture(scope="module")
def referenced(tmp_path_factory, rendered):  # noqa: F811
    """The plain clip with a reference made from the renderer's own truth (positions and angle per frame)."""
    import cv2

    frames, period = rendered
    d = tmp_path_factory.mktemp("referenced")
    tb = fractions.Fraction(1, 12800)
    _encode(frames, d / "plain.mp4", np.arange(len(frames)) * 512, tb)
    # the bob's centre per frame, found independently of tbexp: the darkest blob's centroid against the wall
    xs, ys = [], []
    for img in frames:
        g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(float)
        bg = np.median(g)
        w = np.clip(np.abs(g - bg) - 20.0, 0, None)
        yy, xx = np.mgrid[: g.shape[0], : g.shape[1]]
        xs.append(float((w * xx).sum() / w.sum()))
        ys.append(float((w * yy).sum() / w.sum()))
    t = np.arange(len(frames)) / FPS
    return d, frames, np.array(xs), np.array(ys), t, period


def _pivot(xs, ys):
    """The centre of the least-squares circle through the path (algebraic fit)."""
    a = np.column_stack([xs, ys, np.ones_like(xs)])
    c = np.linalg.lstsq(a, -(xs**2 + ys**2), rcond=None)[0]
    return -c[0] / 2, -c[1] / 2


def test_the_accuracy_script_finds_a_clip_matching_its_reference(referenced):
    d, frames, xs, ys, t, period = referenced
    px, py = _pivot(xs, ys)
    theta_deg = np.degrees(np.arctan2(xs - px, ys - py))  # from the vertical, positive to the image's right
    _truth(d / "plain.truth.npz", frames, (xs, ys), t, theta_deg, period)
    tool = _tool()
    (row,) = [tool.measure(c, r) for c, r in tool.clips_with_reference(str(d))]
    assert row.error == "" and row.pendulum == 1
    assert row.corr_x > 0.999 and row.corr_theta > 0.999 and row.correlation == row.corr_theta
    assert abs(row.period_error) < 0.005 and row.passed
    assert row.frames == len(frames) and row.fps == pytest.approx(FPS)
    table = tool.accuracy_table([row])
    assert table.splitlines()[2].startswith("| `plain.mp4` |") and table.splitlines()[2].endswith("| pass |")


def test_the_accuracy_script_fails_a_track_on_the_wrong_time_base(referenced, tmp_path):
    d, frames, xs, ys, t, period = referenced
    dst = tmp_path / "slow"
    dst.mkdir()
    (dst / "plain.mp4").write_bytes((d / "plain.mp4").read_bytes())
    # a reference whose clock runs 10 % slower: the same frames 44 ms apart
    _truth(dst / "plain.truth.npz", frames, (xs, ys), t * 1.1, np.full(len(frames), np.nan), period * 1.1)
    tool = _tool()
    (row,) = [tool.measure(c, r) for c, r in tool.clips_with_reference(str(dst))]
    assert row.period_error == pytest.approx(-1 / 11, abs=0.005)
    assert row.corr_x < 0.99 and not row.passed
    assert tool.main([str(dst)]) == 1


def _real_clips():
    return real_clips_dir()


@pytest.mark.slow
@pytest.mark.skipif(_real_clips() is None, reason="no real-clips folder (../shared/real-clips) here")
def test_the_real_clips_decode_on_their_true_time_base_and_meet_the_accuracy_bar(capsys):
    """The acceptance of issue #25: every real clip, no hints, corr ≥ 0.998 and period within 1 %."""
    tool = _tool()
    folder = _real_clips()
    rows = [tool.measure(c, r) for c, r in tool.clips_with_reference(str(folder))]
    print(tool.accuracy_table(rows))
    for a in rows:  # the container side: the decoded frames' count and rate are the reference's
        ref = np.load(folder / (Path(a.clip).stem + ".truth.npz"))
        assert a.frames == ref["frame"].size, a.clip
        assert a.fps == pytest.approx(float(ref["fps"]), rel=1e-3), a.clip
    failed = [f"{a.clip}: {a.error or f'corr {a.correlation:.5f}, period error {100 * a.period_error:+.2f} %'}"
              for a in rows if not a.passed]
    assert not failed, "\n".join(failed)
