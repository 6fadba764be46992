"""Fig. 4 in the MLflow UI, in a real browser: a small study, `mlflow ui` on 127.0.0.1, headless Chromium."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

pytestmark = [pytest.mark.slow, pytest.mark.integration]


@pytest.fixture(scope="module")
def ui(tmp_path_factory):
    import mlflow_screenshots as m

    if not Path(m.CHROMIUM).exists():
        pytest.skip("needs Debian's chromium (apt-get install -y chromium)")
    pytest.importorskip("playwright.sync_api")
    d = tmp_path_factory.mktemp("ui")
    runs = d / "runs"
    experiment = m.make_study(runs)
    port = m.free_port()
    url = f"http://127.0.0.1:{port}"
    log = d / "mlflow-ui.log"
    proc = m.start_ui(f"sqlite:///{runs / 'mlflow.db'}", port, log)
    try:
        m.wait_ready(url, proc, log, budget=600)
        yield m, url, experiment, d
    finally:
        m.stop(proc)


def test_every_case_run_and_series_run_carries_its_fig4_series_over_the_grid(ui):
    m, url, experiment, _ = ui
    check = m.rest_check(url, experiment)
    names = set(check["cases"])
    assert {"case1", "case2", "case3", "case2 restitution=0.5", "case2 restitution=0.7"} <= names
    for name, entry in check["cases"].items():
        assert entry["case:fig4/tb_product_normalized"] == [5], name  # one point per grid angle
        assert entry["series:fig4/tb_product_normalized"] == [5, 5, 5], name  # three repeats
        assert max(entry["case:step_vs_energy"]) < 2e-3, name  # the x axis (step) is the input energy
        # a repeat's energy at its angle's mean energy: the 0.05° release scatter moves it by ~6 % at 1.7°
        assert max(entry["series:step_vs_energy"]) < 0.15, name


def test_the_chart_view_draws_the_three_cases_grouped_with_bands(ui):
    m, url, experiment, d = ui
    check = m.rest_check(url, experiment)
    shots = d / "shots"
    dom = m.screenshots(url, check["experiment_id"], shots, d / "profile")
    assert (shots / "mlflow_runs_table.png").stat().st_size > 10_000
    assert (shots / "mlflow_fig4_chart.png").stat().st_size > 10_000  # x axis: fig4/input_energy or step
    assert dom["groups"] >= 5  # case1, case2, case3 and case2 at restitution 0.5, 0.7 as run groups
    assert dom["charts"] >= 5 and dom["traces"] >= 5 * 5  # the fig4 charts, one line (+ band) per group
