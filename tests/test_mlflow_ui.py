"""Fig. 4 in the MLflow UI (3.18): the logging behind it, the saved views, and a real browser on the printed links.

The browser tests (``-m "slow and integration"``) run a small study (the three cases over a
common grid of five angles, three repeats; a restitution sweep of Case 2), start ``mlflow ui``
on 127.0.0.1 in its own process group (killed in a ``finally``), open the links the sweeps
printed in headless Chromium with a fresh profile, read the charts' Plotly data and the
table's headers, and write the screenshots of docs/mlflow.md (docs/figures/mlflow_*.png).
"""

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

CASES = ("case1", "case2", "case3")
FIG4 = ("fig4/bandwidth", "fig4/storage_time", "fig4/tb_product_normalized")


# --- the logging and the views, without a server ---------------------------------------------------

ROWS = [{"theta0_deg": a, "input_energy_mean": e, "input_energy_std": 0.1 * e, "bandwidth_mean": 0.2 + a / 50,
         "bandwidth_std": 0.01 * a, "storage_time_mean": 5.0 - a / 5, "storage_time_std": 0.2,
         "tb_product_mean": 1.2, "tb_product_std": 0.3, "tb_product_normalized_mean": 0.9,
         "tb_product_normalized_std": 0.05} for a, e in ((1.7, 2.1e-4), (5.1, 1.9e-3), (11.2, 9.4e-3))]


def _bands():
    from tbexp.experiment.jobs.joblog import _angle_steps, _band_runs

    steps = _angle_steps(ROWS)
    runs = _band_runs(ROWS, steps, "case2 restitution=0.5", {"case": "case2", "job": "case2 restitution=0.5"},
                      {"case": "case2"})
    return steps, {r.tags["band"]: r for r in runs}


def test_a_jobs_band_runs_average_to_the_mean_and_span_mean_plus_minus_std():
    steps, bands = _bands()
    assert set(bands) == {"mean+std", "mean-std"}
    hi, lo = bands["mean+std"], bands["mean-std"]
    for m in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized"):
        for (s1, a), (s2, b), row in zip(hi.series[f"fig4/{m}"], lo.series[f"fig4/{m}"], ROWS, strict=True):
            assert s1 == s2 == steps[row["theta0_deg"]]
            assert (a + b) / 2 == pytest.approx(row[f"{m}_mean"], rel=1e-12)  # the group's average line
            assert (a - b) / 2 == pytest.approx(row[f"{m}_std"], rel=1e-12)  # its min–max band: ± std


def test_a_jobs_band_runs_share_the_x_axes_input_energy_and_theta0():
    _, bands = _bands()
    for r in bands.values():
        assert [v for _, v in r.series["fig4/input_energy"]] == [row["input_energy_mean"] for row in ROWS]
        assert [v for _, v in r.series["fig4/theta0_deg"]] == [row["theta0_deg"] for row in ROWS]
        assert r.tags["tbexp.kind"] == "band" and r.tags["job"] == "case2 restitution=0.5"


def test_the_fig4_view_groups_the_band_runs_by_job_with_log_x_against_input_energy():
    from tbexp.tracking.views import fig4_view

    v = fig4_view("tags.`tbexp.kind` = 'band'")
    assert v["groupBy"] == {"aggregateFunction": "average", "groupByKeys": [{"mode": "tag", "groupByData": "job"}]}
    assert v["runsHiddenMode"] == "SHOW_ALL"  # not MLflow's default of the first 10 runs
    shown = [c for c in v["compareRunCharts"] if not c["deleted"]]
    # MLflow 3.18 draws log x only against Step: the fig4 steps are the input energy (µJ kg⁻¹ m⁻²)
    energy = {c["metricKey"]: c for c in shown if c["xAxisKey"] == "step"}
    theta = {c["metricKey"]: c for c in shown if c["selectedXAxisMetricKey"] == "fig4/theta0_deg"}
    fig4 = {"fig4/bandwidth", "fig4/storage_time", "fig4/tb_product_normalized"}
    assert set(energy) == set(theta) == fig4 and len(shown) == 6
    assert {c["xAxisScaleType"] for c in energy.values()} == {"log"}
    assert {(c["xAxisKey"], c["xAxisScaleType"]) for c in theta.values()} == {("metric", "linear")}
    assert not any(c["useGlobalXaxisKey"] for c in shown)
    sections = {s["uuid"]: s for s in v["compareRunSections"]}
    assert {c["metricSectionId"] for c in v["compareRunCharts"]} <= set(sections)
    assert {s["columns"] for s in sections.values()} == {1}  # wide cards: every group fits the legend


def test_the_angles_view_shows_mean_and_std_of_the_five_tb_metrics_as_columns():
    from tbexp.tracking.views import angles_view

    cols = angles_view("tags.`tbexp.kind` = 'angle'")["selectedColumns"]
    for m in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy"):
        assert f"metrics.`{m}_mean`" in cols and f"metrics.`{m}_std`" in cols


def test_a_saved_view_is_the_envelope_mlflow_reads_from_its_experiment_tag(tmp_path):
    import json

    from mlflow.tracking import MlflowClient

    from tbexp.tracking.views import SHARED_VIEW_PREFIX, angles_view, save_views, view_link

    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    eid = client.create_experiment("views", artifact_location=str(tmp_path / "art"))
    state = angles_view("tags.`tbexp.kind` = 'angle'")
    save_views(client, eid, {"tbexp-abc-angles": ("angles: study", state)})
    raw = client.get_experiment(eid).tags[f"{SHARED_VIEW_PREFIX}tbexp-abc-angles"]
    env = json.loads(raw)
    assert env["name"] == "angles: study" and isinstance(env["createdAt"], int)
    assert json.loads(env["state"]) == state
    link = view_link("http://127.0.0.1:5000", eid, "tbexp-abc-angles", charts=False)
    assert link == (f"http://127.0.0.1:5000/#/experiments/{eid}/runs?viewStateShareKey=tbexp-abc-angles"
                    "&workflowType=machine_learning&compareRunsMode=TABLE")


# --- a real browser on the printed links -------------------------------------------------------------


@pytest.fixture(scope="module")
def ui(tmp_path_factory):
    import mlflow_screenshots as m

    if not Path(m.CHROMIUM).exists():
        pytest.skip("needs Debian's chromium (apt-get install -y chromium)")
    pytest.importorskip("playwright.sync_api")
    d = tmp_path_factory.mktemp("ui")
    runs = d / "runs"
    experiment, links = m.make_study(runs)
    port = m.free_port()
    url = f"http://127.0.0.1:{port}"
    log = d / "mlflow-ui.log"
    proc = m.start_ui(f"sqlite:///{runs / 'mlflow.db'}", port, log)
    try:
        m.wait_ready(url, proc, log, budget=900)
        check = m.rest_check(url, experiment)
        shots = d / "shots"
        dom = m.screenshots(url, links, shots, d / "fresh-profile")
        docs = ROOT / "docs" / "figures"
        for png in shots.glob("mlflow_*.png"):  # the screenshots of docs/mlflow.md
            if png.name != "mlflow_failure.png":
                shutil.copy(png, docs / png.name)
        (d / "dom.json").write_text(json.dumps(dom, indent=1, ensure_ascii=False))
        yield {"m": m, "url": url, "links": links, "check": check, "dom": dom,
               "means": m.case_means(url, check["experiment_id"])}
    finally:
        m.stop(proc)


def _legend(plot):
    return {e["label"].split(" (fig4/")[0] for e in plot["legend"] if e["shown"]}


@pytest.mark.parametrize("sweep", ["cases", "restitution"])
@pytest.mark.slow
@pytest.mark.integration
def test_each_sweep_prints_a_fig4_link_in_the_training_view(ui, sweep):
    links = ui["links"][sweep]
    fig4 = [v for k, v in links.items() if k.startswith("Fig. 4")]
    assert len(fig4) == 1 and "workflowType=machine_learning" in fig4[0] and "viewStateShareKey=" in fig4[0]
    assert any(k.startswith("angles") for k in links)


@pytest.mark.slow
@pytest.mark.integration
def test_the_printed_link_lands_in_the_model_training_view_in_a_fresh_profile(ui):
    dom = ui["dom"]
    mode = dom["mode"]
    assert mode["shifted"] and mode["highlight"] == pytest.approx(0.67, abs=0.05)  # the switch on "Model training"
    assert mode["stored"] is None  # nothing remembered in the fresh profile: the link chose the mode
    assert dom["genai_page"] == 0 and "Runs" in mode["nav"]  # not the GenAI "Send your first trace" page


@pytest.mark.slow
@pytest.mark.integration
def test_fig4_against_input_energy_opens_on_a_log_axis_with_the_three_cases_banded(ui):
    energy = ui["dom"]["energy"]
    assert sorted(p["title"] for p in energy) == sorted(FIG4)
    for p in energy:
        assert p["xtype"] == "log" and p["xtitle"] == "Step", p["title"]
        bands = [t for t in p["traces"] if t["fill"] != "none"]
        assert len(bands) == 3, p["title"]  # one band per case
        assert _legend(p) == set(CASES), p["title"]  # every case in every legend, shown


def _points(trace, x=round):
    return [(x(a), b) for a, b in zip(trace["x"], trace["y"], strict=True) if a is not None and b is not None]


def _close(a, b):
    return a[0] == b[0] and abs(a[1] - b[1]) <= 1e-9 * max(1.0, abs(b[1]))


@pytest.mark.slow
@pytest.mark.integration
def test_the_bands_span_mean_plus_minus_std_and_the_lines_are_the_means(ui):
    means = ui["means"]  # job -> metric -> step -> (mean, std), from the case runs
    for p in ui["dom"]["energy"]:
        bands = [_points(t) for t in p["traces"] if t["fill"] != "none"]
        lines = [_points(t) for t in p["traces"] if t["fill"] == "none"]
        for job in CASES:
            series = means[job][p["title"]]
            low = min(series)
            hi = [(s, m + sd) for s, (m, sd) in series.items()]
            # MLflow 3.18 drops the band's lower edge at the smallest step on a log axis (an off-by-one
            # in its band for log x: docs/mlflow.md); every other edge point is mean ± std
            lo = [(s, m - sd) for s, (m, sd) in series.items() if s != low]
            assert any(all(any(_close(q, pt) for q in band) for pt in hi + lo) for band in bands), (p["title"], job)
            mean = sorted((s, m) for s, (m, _) in series.items())
            assert any(len(ln) == len(mean) and all(map(_close, ln, mean)) for ln in lines), (p["title"], job)


@pytest.mark.slow
@pytest.mark.integration
def test_the_theta0_bands_span_mean_plus_minus_std_at_every_angle(ui):
    means = ui["means"]
    for p in ui["dom"]["theta0"]:
        bands = [sorted(y for _, y in _points(t, float)) for t in p["traces"] if t["fill"] != "none"]
        for job in CASES:
            edges = sorted([m + sd for m, sd in means[job][p["title"]].values()]
                           + [m - sd for m, sd in means[job][p["title"]].values()])
            assert any(len(b) == len(edges) and all(abs(a - e) <= 1e-9 * max(1.0, abs(e)) for a, e in
                                                    zip(b, edges, strict=True)) for b in bands), (p["title"], job)


@pytest.mark.slow
@pytest.mark.integration
def test_fig4_against_theta0_is_on_the_same_page_with_the_three_cases_banded(ui):
    theta = ui["dom"]["theta0"]
    assert sorted(p["title"] for p in theta) == sorted(FIG4)
    for p in theta:
        assert p["xtitle"] == "fig4/theta0_deg"
        assert len([t for t in p["traces"] if t["fill"] != "none"]) == 3
        assert _legend(p) == set(CASES)
        xs = sorted({x for t in p["traces"] for x in t["x"] if x is not None})
        assert xs == pytest.approx([1.7, 3.3, 5.1, 8.6, 11.2])


@pytest.mark.slow
@pytest.mark.integration
def test_the_restitution_sweep_draws_both_restitutions_on_one_chart(ui):
    rest = ui["dom"]["restitution"]
    assert sorted(p["title"] for p in rest) == sorted(FIG4)
    for p in rest:
        assert p["xtype"] == "log"
        assert len([t for t in p["traces"] if t["fill"] != "none"]) == 2
        assert _legend(p) == {"case2 restitution=0.5", "case2 restitution=0.7"}


@pytest.mark.slow
@pytest.mark.integration
def test_the_angle_table_opens_with_the_mean_and_std_of_the_five_tb_metrics(ui):
    headers = " ".join(ui["dom"]["table_headers"])
    for m in ("bandwidth", "storage_time", "tb_product", "tb_product_normalized", "input_energy"):
        assert f"{m}_mean" in headers and f"{m}_std" in headers, m
    assert ui["dom"]["table_rows"] == 15  # 3 cases x 5 angles


@pytest.mark.slow
@pytest.mark.integration
def test_every_case_run_and_series_run_carries_its_fig4_series_over_the_grid(ui):
    check = ui["check"]
    names = set(check["cases"])
    assert {"case1", "case2", "case3", "case2 restitution=0.5", "case2 restitution=0.7"} <= names
    for name, entry in check["cases"].items():
        assert entry["case:fig4/tb_product_normalized"] == [5], name  # one point per grid angle
        assert entry["series:fig4/tb_product_normalized"] == [5, 5, 5], name  # three repeats
        assert max(entry["case:step_vs_energy"]) < 2e-3, name  # the x axis (step) is the input energy
        # a repeat's energy at its angle's mean energy: the 0.05° release scatter moves it by ~6 % at 1.7°
        assert max(entry["series:step_vs_energy"]) < 0.15, name
