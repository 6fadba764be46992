"""The video and csv sources: a study on disk, run by the framework, failures recorded."""

import math

import numpy as np
import pytest
from helpers import compose_cfg, run_tbexp
from mlflow.tracking import MlflowClient

import tbexp
from tbexp.experiment.run.runner import run_study
from tbexp.sources import render_video, write_csv_record

OV = ["progress=false", "tracking.enabled=false", "figures.curve_points=2"]


def _measured(rec, seed):
    """A simulated test as a tracker would export it: noisy angle, no exact velocity."""
    rng = np.random.default_rng(seed)
    theta = rec.theta + math.radians(0.005) * rng.standard_normal(rec.t.size)
    return rec.replace(theta=theta)


@pytest.fixture
def csv_study(tmp_path):
    root = tmp_path / "study"
    for ang in (1.0, 8.6):
        d = root / "case2" / f"{ang:g}deg"
        d.mkdir(parents=True)
        for k in range(2):
            rec = tbexp.simulate("case2", ang + 0.03 * k, duration=40.0, settle=5.0)
            write_csv_record(_measured(rec, k), d / f"rep{k + 1:02d}.csv")
    (root / "case2" / "5.1deg").mkdir()  # an empty angle folder
    (root / "case2" / "8.6deg" / "rep03.csv").write_text("t,theta\n0.0,abc\n")  # a broken export
    return root


def test_csv_study_runs_every_file_found_and_records_the_failures(csv_study, tmp_path):
    cfg = compose_cfg(OV + ["case=case2", "source=csv", f"source.root={csv_study}"], runs_dir=tmp_path / "runs")
    out = run_study(cfg)
    by = {(r.theta0_deg, r.repeat): r for r in out.results}
    assert len(out.results) == 6
    assert not by[(5.1, 0)].ok and "empty folder" in by[(5.1, 0)].errors["source"]
    bad = by[(8.6, 2)]
    assert not bad.ok and "rep03.csv" in bad.errors["source"]
    rows = {r["theta0_deg"]: r for r in out.rows}
    assert rows[8.6]["bandwidth_n"] == 2 and rows[8.6]["tests_failed"] == 1
    assert rows[1.0]["bandwidth_n"] == 2
    # the measured chain gives the simulated numbers (differentiated, 10 Hz filtered)
    ref = tbexp.simulate("case2", 8.6, duration=40.0, settle=5.0)
    m = by[(8.6, 0)].metrics
    assert m["input_energy"] == pytest.approx(ref.meta["input_energy"], rel=1e-3)
    assert m["tb_product_normalized"] < 0.5


def test_csv_study_results_are_cached_by_file_content(csv_study, tmp_path):
    ov = OV + ["case=case2", "source=csv", f"source.root={csv_study}"]
    run_study(compose_cfg(ov, runs_dir=tmp_path / "runs"))
    f = csv_study / "case2" / "1deg" / "rep01.csv"
    rec = tbexp.simulate("case2", 1.2, duration=40.0, settle=5.0)
    write_csv_record(_measured(rec, 9), f)  # a re-exported file: its test is recomputed
    again = run_study(compose_cfg(ov, runs_dir=tmp_path / "runs"))
    assert again.cached == len(again.results) - 1


def test_a_missing_dataset_folder_is_a_clear_error(tmp_path):
    cfg = compose_cfg(OV + ["case=case2", "source=csv", f"source.root={tmp_path / 'nowhere'}"])
    with pytest.raises(Exception, match="nowhere"):
        run_study(cfg)


@pytest.mark.integration
def test_video_study_from_the_command_line_reaches_mlflow(tmp_path):
    root = tmp_path / "videos"
    d = root / "case2" / "11.2deg"
    d.mkdir(parents=True)
    rec = tbexp.simulate("case2", 11.2, duration=8.0)
    render_video(rec, d / "rep01.mp4", resolution=(1280, 320), subframes=2, seed=3)
    (d / "rep02.mp4").write_bytes(b"this is not a video")
    runs = tmp_path / "runs"
    out = run_tbexp("source=video", f"source.root={root}", "case=case2", "figures.curve_points=2", "progress=false",
                    f"runs_dir={runs}", "tracking.experiment=video", f"hydra.run.dir={tmp_path / 'h'}", cwd=tmp_path)
    assert out.returncode == 3, out.stderr[-3000:]  # finished, one test failed (exit-code contract)
    assert "rep02.mp4" in out.stdout  # the bad file is reported, the study went on
    client = MlflowClient(tracking_uri=f"sqlite:///{runs / 'mlflow.db'}")
    exp = client.get_experiment_by_name("video")
    (angle,) = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'angle'")
    assert angle.data.metrics["bandwidth_n"] == 1 and angle.data.metrics["tests_failed"] == 1
    (case,) = client.search_runs([exp.experiment_id], filter_string="tags.`tbexp.kind` = 'case'")
    assert case.data.tags["source"] == "video"


@pytest.mark.slow
def test_virtual_experiment_renders_and_tracks_each_repeat(tmp_path):
    cfg = compose_cfg(OV + ["case=case2", "case.angles_deg=[11.2]", "repeats=1", "source.render=true",
                            "source.duration=30", "+source.options.render.resolution=[1280,320]",
                            "+source.options.render.subframes=3"], runs_dir=tmp_path / "runs")
    out = run_study(cfg)
    (r,) = out.results
    assert r.ok, r.errors
    # the same chain on the noise-free simulated angle (tracking adds ~0.0005 deg rms)
    ref = tbexp.simulate("case2", r.info["theta0_actual_deg"], duration=30.0, settle=5.0,
                         restitution=r.info["restitution_actual"])
    from tbexp.signal import velocity_acceleration

    om, _ = velocity_acceleration(ref.t, ref.theta)
    m_ref = tbexp.analyze(ref.replace(omega=om))
    assert r.metrics["bandwidth"] == pytest.approx(m_ref["bandwidth"], rel=0.02)
    assert r.metrics["storage_time"] == pytest.approx(m_ref["storage_time"], rel=0.02)
