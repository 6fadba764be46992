"""A reduced reproduction of the paper (2 repeats) and the paper's figure functions."""


import numpy as np
import pytest

from tbexp.experiment.cache.results import results_table
from tbexp.figures.tb import tb_energy_figure
from tbexp.figures.wavelet import Fig3Panel, decay_rates_figure, fig3_figure, harmonic_separation_figure
from tbexp.model.cases import case_model
from tbexp.paper import FRICTION_LIMIT, at_energy, case3_claims, noise_free, run_cases, wavelet_and_ridge
from tbexp.signal import envelope


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    return run_cases(tmp_path_factory.mktemp("paper"), repeats=2, curve_points=4)


def _rows(st):
    return [r for r in st.rows if "tb_product_normalized_mean" in r]


def test_reduced_reproduction_qualitative(studies):
    for st in studies.values():
        assert not st.failed
    for r in _rows(studies["case1"]):
        assert 0.92 <= r["tb_product_normalized_mean"] <= 1.02, r
    for r in _rows(studies["case2"]):
        if r["n_impacts_mean"] > 0:
            assert r["tb_product_normalized_mean"] < 0.5, r
    for r in _rows(studies["case3"]):
        if r["n_impacts_mean"] > 0:
            assert r["tb_product_normalized_mean"] < 0.6, r
    # above Case 1 below the impact energy: the noise-free model (the repeats' scatter,
    # ~1-6 %, is larger than the effect, +0.2..+2 %: see docs/reproducing-the-paper.md)
    claims = case3_claims(case_model("case3"), case_model("case1"), [1.9, 2.9, 3.3, 4.6])
    assert all(c.holds for c in claims), claims


def test_fig4_shared_axes_and_legend_outside(studies):
    fig = tb_energy_figure({k: {"rows": studies[k].rows, "curve": results_table(studies[k].curve)}
                            for k in ("case1", "case2", "case3")})
    axes = fig.axes
    assert len(axes) == 3 and all(ax.get_xscale() == "log" for ax in axes)
    assert all(ax.get_legend() is None for ax in axes) and fig.legends
    # three model curves per panel; the curve's numbers are the analysis'
    curve = sorted(results_table(studies["case2"].curve), key=lambda r: r["input_energy"])
    line = [ln for ln in axes[1].get_lines() if "Case 2" in ln.get_label()][0]
    np.testing.assert_allclose(line.get_ydata(), [r["storage_time"] for r in curve])


def test_fig3_panels_and_ridge():
    import tbexp

    panels = []
    for case, a in (("case1", 6.0), ("case2", 8.6)):
        rec = tbexp.simulate(case, a, duration=40.0)
        spec, ridge = wavelet_and_ridge(rec)
        panels.append(Fig3Panel(case, rec, envelope(rec.t, rec.omega), spec, ridge))
    fig = fig3_figure(panels)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(axes) == 4
    wav = axes[1]
    assert wav.get_yscale() == "log"
    ridge_line = [ln for ln in wav.get_lines() if ln.get_label() == "fundamental ridge"][0]
    f = np.asarray(ridge_line.get_ydata())
    assert np.median(f) == pytest.approx(0.4496, rel=0.02)  # Case 1 fundamental


def test_extended_data_figures_mark_the_storage_time():
    a, rec, sep, dec = at_energy(case_model("case2"), "case2")
    fig = harmonic_separation_figure(sep)
    assert len([ax for ax in fig.axes if ax.get_label() != "<colorbar>"]) == 6
    fig = decay_rates_figure(dec)
    ax = fig.axes[0]
    vline = [ln for ln in ax.get_lines() if ln.get_label().startswith("storage time")][0]
    assert vline.get_xdata()[0] == pytest.approx(a.storage_time, rel=1e-9)
    assert len([ln for ln in ax.get_lines() if ln.get_label() in ("full signal", "fundamental", "2nd harmonic")]) == 3
    # Case 2 near 1e-2: the 2nd harmonic dies within ~5 s, the fundamental lasts > 4x longer
    assert a.second_harmonic_life < 6.0 and a.fundamental_life > 4 * a.second_harmonic_life


def test_case3_second_harmonic_gains_energy_and_normalisation():
    a, *_ = at_energy(case_model("case3"), "case3")
    assert a.n_impacts == 0 and a.tb_product_normalized > 1.0
    assert a.second_harmonic_min_rate < 0  # it gains energy for a while (paper, Ext. Data Fig. 4)
    assert FRICTION_LIMIT == pytest.approx(1.77557, abs=1e-5)
    _, m = noise_free(case_model("case1"), 0.7)
    assert m["tb_product"] == pytest.approx(1.75, abs=0.03)


@pytest.mark.slow
def test_paper_command_quick(tmp_path):
    from tbexp.cli.commands.paper import main

    assert main(["--quick", "--runs-dir", str(tmp_path)]) == 0
    figs = sorted(p.name for p in (tmp_path / "paper" / "figures").glob("*.png"))
    assert len(figs) == 7
    assert "| Case 3 storage time" in (tmp_path / "paper" / "results.md").read_text()
    # the run is in the study's store (runs/mlflow.db, as `make run`'s), in its own experiment
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    exp = client.get_experiment_by_name("tbexp-paper-figures")
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 1 and runs[0].data.tags["tbexp.kind"] == "paper"
    assert not (tmp_path / "paper" / "mlflow.db").exists()
