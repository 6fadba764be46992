"""The job's printed summary: ``analyzers=full`` says where its extra metrics are and prints their per-angle means."""

from tbexp.experiment.jobs.job import _more_metrics

BASE = {"input_energy_mean": 1e-2, "bandwidth_mean": 0.26, "bandwidth_std": 0.0, "storage_time_mean": 1.4,
        "tb_product_mean": 0.37, "tb_product_normalized_mean": 0.21, "n_impacts_mean": 9.0}


def test_the_full_analysis_prints_the_per_angle_means_of_its_extra_metrics_and_where_they_are():
    rows = [{"theta0_deg": 3.3, **BASE, "alpha_h1_mean": 0.9076, "eq4_harmonic_term_mean": 0.02193},
            {"theta0_deg": 8.6, **BASE, "alpha_h1_mean": 0.8339, "eq4_harmonic_term_mean": 0.03517}]
    lines = _more_metrics(rows)
    assert lines[0].startswith("2 more metrics, per-angle means (all in angles.csv; in MLflow as <metric>_mean")
    assert lines[1].split()[-2:] == ["3.30", "8.60"]
    assert lines[2].split() == ["alpha_h1", "0.9076", "0.8339"]
    assert lines[3].split() == ["eq4_harmonic_term", "0.02193", "0.03517"]


def test_the_default_analysis_prints_no_extra_metrics_block():
    assert _more_metrics([{"theta0_deg": 3.3, **BASE}]) == []
