"""The runner: seeded repeats, failures recorded, per-angle statistics."""

import math

import numpy as np
import pytest
from helpers import SMALL, compose_cfg

import tbexp
from tbexp.experiment.cache.results import TestResult, aggregate
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import prepare
from tbexp.sources.simulated import SimulatedSource

FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false"]


def _metrics(outcome):
    return {(r.theta0_deg, r.repeat): r.metrics for r in outcome.results}


def test_same_seed_same_config_gives_bit_identical_results(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[3.3,8.6]", "force=true"]
    a = run_study(compose_cfg(ov, runs_dir=tmp_path / "a"))
    b = run_study(compose_cfg(ov, runs_dir=tmp_path / "b"))
    assert _metrics(a) == _metrics(b)
    assert all(r.ok for r in a.results)


def test_different_seeds_give_different_repeats(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[8.6]"]
    a = run_study(compose_cfg(ov + ["seed=1"], runs_dir=tmp_path))
    b = run_study(compose_cfg(ov + ["seed=2"], runs_dir=tmp_path))
    assert _metrics(a) != _metrics(b)


def test_repeats_of_one_angle_differ_with_noise(tmp_path):
    out = run_study(compose_cfg(FAST + ["case=case2", "case.angles_deg=[8.6]"], runs_dir=tmp_path))
    bws = [r.metrics["bandwidth"] for r in out.results]
    assert len(set(bws)) == len(bws) == 2


def test_noise_off_repeats_equal_the_noise_free_simulation(tmp_path):
    cfg = compose_cfg(FAST + ["case=case2", "case.angles_deg=[8.6]", "source.noise.enabled=false"], runs_dir=tmp_path)
    study = prepare(cfg)
    recs = [study.source.load(s) for s in study.source.tests()]
    ref = tbexp.simulate("case2", 8.6, duration=40.0, settle=5.0)
    for rec in recs:
        np.testing.assert_array_equal(rec.theta, ref.theta)
        np.testing.assert_array_equal(rec.omega, ref.omega)
    out = run_study(cfg)
    assert len({r.metrics["bandwidth"] for r in out.results}) == 1
    assert out.results[0].metrics["bandwidth"] == tbexp.analyze(ref)["bandwidth"]


def test_scatter_follows_the_configured_rms(tmp_path):
    cfg = compose_cfg(["case=case2", "repeats=400", "source.duration=1", "case.angles_deg=[8.6]"], runs_dir=tmp_path)
    src = prepare(cfg).source
    draws = [src.draw(s) for s in src.tests()]
    dth = np.array([d["theta0_deg"] - 8.6 for d in draws])
    dr = np.array([d["overrides"]["restitution"] - 0.6 for d in draws])
    assert abs(dth.std() - 0.05) < 0.006 and abs(dth.mean()) < 0.01
    assert abs(dr.std() - 0.02) < 0.0025 and abs(dr.mean()) < 0.004


def test_measurement_noise_goes_through_the_butterworth_chain(tmp_path):
    cfg = compose_cfg(FAST + ["case=case1", "case.angles_deg=[6.0]"], runs_dir=tmp_path)
    src = prepare(cfg).source
    rec = src.load(src.tests()[0])
    ref = tbexp.simulate("case1", math.degrees(rec.meta["theta0"]), duration=40.0)
    noise = np.degrees(rec.theta - ref.theta)
    assert abs(noise.std() - 0.005) < 0.0005
    assert rec.meta["differentiated"]
    inner = slice(240, -240)
    err = np.sqrt(np.mean((rec.omega[inner] - ref.omega[inner]) ** 2))
    assert err < 0.02 * np.abs(ref.omega).max()


def test_a_failing_test_is_recorded_and_the_sweep_goes_on(tmp_path):
    # 2 s records: too short for three envelope maxima at 1.5 deg (Case 1 decays slowly)
    out = run_study(compose_cfg(FAST + ["case=case1", "case.angles_deg=[1.5]", "source.duration=2"],
                                runs_dir=tmp_path))
    assert len(out.results) == 2
    for r in out.results:
        assert not r.ok
        assert "envelope" in r.errors and "maxima" in r.errors["envelope"]
        assert r.errors["bandwidth"].startswith("skipped")
        assert "input_energy" in r.metrics  # independent analyzers still ran
    row = out.rows[0]
    assert row["tests_failed"] == 2 and row["tests_ok"] == 0
    # failed tests do not enter the per-angle statistics (issue 15, P9)
    assert row["input_energy_n"] == 0 and "bandwidth_n" not in row


def test_a_source_failure_is_recorded_per_test(tmp_path):
    study = prepare(compose_cfg(FAST + ["case=case2", "case.angles_deg=[8.6]"], runs_dir=tmp_path))

    class Exploding(SimulatedSource):
        def load(self, spec):
            if spec.repeat == 1:
                raise OSError(f"cannot read test {spec.test_id}")
            return super().load(spec)

    study.source = Exploding(source_cfg=study.cfg["source"], case_cfg=study.cfg["case"], repeats=2, seed=0)
    out = run_study(study.cfg, study=study)
    bad = [r for r in out.results if not r.ok]
    assert len(bad) == 1 and "cannot read test case2/8.6deg/rep02" in bad[0].errors["source"]
    assert out.rows[0]["bandwidth_n"] == 1


def test_per_angle_statistics_are_mean_sample_std_and_count():
    rs = [TestResult("c", 1.0, k, key=str(k), metrics={"m": v}) for k, v in enumerate([1.0, 2.0, 4.0])]
    rs.append(TestResult("c", 1.0, 3, key="x", errors={"envelope": "too few maxima"}))
    row = aggregate(rs)[0]
    assert row["m_mean"] == pytest.approx(7 / 3)
    assert row["m_std"] == pytest.approx(np.std([1, 2, 4], ddof=1))
    assert row["m_n"] == 3 and row["tests"] == 4 and row["tests_failed"] == 1


def test_paper_metrics_are_aggregated_for_every_angle(tmp_path):
    out = run_study(compose_cfg(FAST + ["case=case2", "case.angles_deg=[1.0,8.6]"], runs_dir=tmp_path))
    for row in out.rows:
        for m in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy"):
            assert row[f"{m}_n"] == 2
            assert math.isfinite(row[f"{m}_mean"]) and row[f"{m}_std"] >= 0
    lo, hi = out.rows
    assert hi["tb_product_normalized_mean"] < 0.6 < lo["tb_product_normalized_mean"]


def test_process_pool_gives_the_same_numbers_as_serial(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[3.3,8.6]", "force=true"]
    serial = run_study(compose_cfg(ov, runs_dir=tmp_path / "s"))
    pooled = run_study(compose_cfg(ov + ["workers=2"], runs_dir=tmp_path / "p"))
    assert _metrics(serial) == _metrics(pooled)


def test_a_rerun_from_the_cache_reports_no_stage_time_it_did_not_spend(tmp_path):
    ov = FAST + ["case=case2", "case.angles_deg=[8.6]"]
    first = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert first.cached == 0 and first.timings["sum_load"] > 0 and first.timings["sum_analysis"] > 0
    again = run_study(compose_cfg(ov, runs_dir=tmp_path))
    assert again.cached == len(again.results) > 0
    # the job's timings line sums this run's work: the reused tests' load and analysis were not redone
    assert again.timings["sum_load"] == 0.0 and again.timings["sum_analysis"] == 0.0
    assert [r.metrics for r in again.results] == [r.metrics for r in first.results]
