"""The dataset layout ROOT/<case>/<angle>deg/<repeat>.<ext> and its sidecar calibration."""

from __future__ import annotations

import numpy as np
import pytest

import tbexp
from tbexp.sources import (
    DatasetError,
    discover,
    load_calibration,
    load_entry,
    render_video,
    write_csv_record,
)
from tbexp.sources.dataset import parse_angle_folder


def _tree(root, files):
    for rel in files:
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(b"")


def test_parse_angle_folder():
    assert parse_angle_folder("11.2deg") == 11.2
    assert parse_angle_folder("0p7deg") == 0.7
    assert parse_angle_folder("5deg") == 5.0
    assert parse_angle_folder("notes") is None


def test_discover_sorted_with_sidecars(tmp_path):
    _tree(tmp_path, [
        "case2/11.2deg/rep10.mp4", "case2/11.2deg/rep2.mp4", "case2/11.2deg/rep1.MOV",
        "case2/1.5deg/rep01.csv", "case2/1.5deg/readme.txt", "case2/9.6deg/.hidden.mp4",
        "case2/misc/rep01.mp4", "case3/2.5deg/rep01.mp4",
    ])
    (tmp_path / "tbexp.yaml").write_text(
        "calibration:\n  fps: 240\n  scale_px_per_m: 3900\ncases:\n  case2:\n    calibration:\n      rest_px: [812.5, 640.0]\n"
    )
    (tmp_path / "case2" / "tbexp.yaml").write_text("calibration:\n  scale_px_per_m: 3910\n")
    entries = discover(tmp_path, "case2")
    got = [(e.theta0_deg, e.repeat, e.kind) for e in entries]
    assert got == [(1.5, "rep01", "csv"), (9.6, None, "empty"), (11.2, "rep1", "video"),
                   (11.2, "rep2", "video"), (11.2, "rep10", "video")]
    cal = entries[0].calibration
    assert cal == {"fps": 240, "scale_px_per_m": 3910, "rest_px": (812.5, 640.0)}
    assert load_calibration(tmp_path, "case3") == {"fps": 240, "scale_px_per_m": 3900}
    with pytest.raises(DatasetError, match="empty folder") as exc:
        load_entry(entries[1])
    assert exc.value.path.endswith("9.6deg")


def test_missing_and_empty_folders(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        discover(tmp_path / "nope", "case2")
    with pytest.raises(DatasetError, match="no folder for case 'case2'") as exc:
        discover(tmp_path, "case2")
    assert exc.value.path.endswith("case2")
    (tmp_path / "case2" / "3.3deg").mkdir(parents=True)
    with pytest.raises(DatasetError, match="no recordings") as exc:
        discover(tmp_path, "case2")
    assert str(tmp_path / "case2") in str(exc.value)


def test_bad_sidecar(tmp_path):
    _tree(tmp_path, ["case1/6deg/rep01.csv"])
    (tmp_path / "tbexp.yaml").write_text("calibration:\n  scael_px_per_m: 3900\n")
    with pytest.raises(DatasetError, match="unknown calibration keys") as exc:
        discover(tmp_path, "case1")
    assert "tbexp.yaml" in str(exc.value)
    (tmp_path / "tbexp.yaml").write_text("calibration: [1, 2\n")
    with pytest.raises(DatasetError, match="cannot read the sidecar"):
        discover(tmp_path, "case1")


def test_load_entry_dispatches_video_and_csv(tmp_path):
    sim = tbexp.simulate("case2", 1.0, duration=1.0, rate=240.0)
    folder = tmp_path / "case2" / "1.0deg"
    folder.mkdir(parents=True)
    truth = render_video(sim, folder / "rep01.mp4", scale_px_per_m=3900.0, resolution=(480, 360), seed=1)
    write_csv_record(sim, folder / "rep02.csv")
    (tmp_path / "tbexp.yaml").write_text(
        f"calibration:\n  method: paper\n  scale_px_per_m: 3900.0\n  rest_px: [{truth.rest_px[0]}, {truth.rest_px[1]}]\n  fps: 240\n"
    )
    video, csv = discover(tmp_path, "case2")
    rv = load_entry(video)
    rc = load_entry(csv)
    for rec, src in ((rv, "video"), (rc, "csv")):
        assert rec.meta["source"] == src
        assert rec.meta["case"] == "case2" and rec.meta["theta0_deg"] == 1.0
    assert rv.meta["repeat"] == "rep01" and rc.meta["repeat"] == "rep02"
    assert np.degrees(np.sqrt(np.mean((rv.theta - truth.theta) ** 2))) < 0.01
    np.testing.assert_allclose(rc.theta, sim.theta, atol=1e-9)
    # the sidecar's fps is the "config": a file at another rate is reported
    (tmp_path / "tbexp.yaml").write_text("calibration:\n  fps: 120\n")
    (video,) = [e for e in discover(tmp_path, "case2") if e.kind == "video"]
    with pytest.raises(tbexp.sources.FrameRateError, match="disagrees"):
        load_entry(video)
