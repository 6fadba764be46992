"""Fig. 4 drawn in the jobs' figure process: the same PNG, logged last, never losing the runs."""

from __future__ import annotations

import contextlib
import logging
import sqlite3

import pytest
from helpers import SMALL, TBEXP, cached_count, compose_cfg, interrupt_after_first_result

from tbexp.experiment.jobs import figure_process as fp_mod
from tbexp.experiment.jobs.figure_process import FigureProcess, close_figure_process, draw_png, figure_process

ROWS = [{"theta0_deg": a, "input_energy_mean": e, "input_energy_std": 0.1 * e, "bandwidth_mean": 0.2 + a / 50,
         "bandwidth_std": 0.01, "storage_time_mean": 5.0 - a / 5, "storage_time_std": 0.2,
         "tb_product_normalized_mean": 0.9, "tb_product_normalized_std": 0.05}
        for a, e in ((1.0, 2e-4), (4.0, 3e-3), (8.6, 1.4e-2))]
CURVE = [{"input_energy": e, "bandwidth": 0.2 + e, "storage_time": 4.0, "tb_product_normalized": 0.95}
         for e in (1e-4, 1e-3, 1e-2, 2e-2)]
DATA = {"cases": {"case2": {"rows": ROWS, "curve": CURVE, "curve_measured": CURVE}}, "title": "t"}


@pytest.fixture
def helper():
    fp = FigureProcess()
    fp.start(90)
    yield fp
    fp.close(kill=True)


def test_the_figure_process_draws_the_png_the_parent_would_draw(helper):
    pending = helper.submit("tb_energy", 90, **DATA)
    assert helper.started and pending._future is not None  # drawn over there
    assert pending.result() == draw_png("tb_energy", 90, DATA) and pending.error is None
    assert pending.waited >= 0.0


def test_a_figure_that_raises_is_reported_with_its_error_not_raised(helper):
    pending = helper.submit("tb_energy", 90, **{**DATA, "normalization": "not a number"})
    assert pending.result() is None and pending.error.startswith("ValueError")
    with pytest.raises(RuntimeError, match="figure 'tb_energy' failed: ValueError"):
        pending.png()


def test_a_dead_figure_process_is_replaced_by_drawing_in_the_parent(helper):
    helper.submit("tb_energy", 90, **DATA).result()  # the helper is up
    for p in helper._pool._processes.values():
        p.kill()
        p.join(600)
    assert helper.submit("tb_energy", 90, **DATA).result() == draw_png("tb_energy", 90, DATA)


def _case_run(db):
    con = sqlite3.connect(db)
    try:
        (rid,) = con.execute("SELECT r.run_uuid FROM runs r JOIN tags t ON t.run_uuid = r.run_uuid "
                             "WHERE t.key = 'tbexp.kind' AND t.value = 'case'").fetchone()
        tags = dict(con.execute("SELECT key, value FROM tags WHERE run_uuid = ?", (rid,)))
        (n,) = con.execute("SELECT COUNT(*) FROM runs").fetchone()
        (uri,) = con.execute("SELECT artifact_uri FROM runs WHERE run_uuid = ?", (rid,)).fetchone()
    finally:
        con.close()
    return rid, tags, n, uri.removeprefix("file://")


def test_the_job_logs_the_figure_process_png_as_its_fig4(tmp_path):
    from tbexp.experiment.jobs.job import case_figure_data, run_job
    from tbexp.experiment.run.runner import run_study

    cfg = compose_cfg([*SMALL, "case=case2", "case.angles_deg=[1.0,8.6]"], runs_dir=tmp_path)
    out = run_job(cfg)
    assert figure_process().started  # the helper drew it, and stays for the next job
    rid, tags, _, art = _case_run(tmp_path / "mlflow.db")
    assert out["failed"] == 0 and tags["tbexp.complete"] == "true"
    assert out["timings"]["case_figures"] >= 0.0 and out["timings"]["logging"] > 0.0
    (kw,) = case_figure_data(run_study(cfg)).values()  # the same outcome, from the cache
    with open(f"{art}/fig4_case2.png", "rb") as f:
        assert f.read() == draw_png("tb_energy", 110, kw)


def test_a_failing_fig4_is_reported_and_the_jobs_runs_are_kept(tmp_path, monkeypatch, caplog):
    from tbexp.experiment.jobs.job import run_job

    close_figure_process()  # the next helper is forked with the broken figure below
    monkeypatch.setitem(fp_mod.FIGURES, "tb_energy", ("tbexp.figures.no_such_module", "f"))
    with caplog.at_level(logging.WARNING, logger="tbexp"):
        out = run_job(compose_cfg([*SMALL, "case=case2", "case.angles_deg=[1.0,8.6]"], runs_dir=tmp_path))
    close_figure_process()  # later tests get a helper with the real figure
    rid, tags, n, art = _case_run(tmp_path / "mlflow.db")
    assert out["failed"] == 0 and out["tests"] == 4 and tags["tbexp.complete"] == "true"
    assert n > 4  # the case, angle, series and test runs
    assert tags["tbexp.figure_error.fig4_case2.png"].startswith("ModuleNotFoundError")
    assert "figure fig4_case2.png of case2 failed (ModuleNotFoundError" in caplog.text
    import os

    assert "angles.csv" in os.listdir(art) and "fig4_case2.png" not in os.listdir(art)


@pytest.mark.integration  # a process test: whole `tbexp` runs as processes (signals; docs/testing.md)
def test_ctrl_c_with_the_figure_process_running_exits_130_keeps_the_tests_and_leaves_no_process(tmp_path):
    import os
    import signal
    import time

    # tracking and figures on (the helper is started before the tests); long records: the signal lands mid-run
    cmd = [*TBEXP, "case=case2", "repeats=400", "case.angles_deg=[3.3]",
           "source.duration=600", "figures.curve_points=3", "progress=false", f"runs_dir={tmp_path / 'runs'}"]
    proc, err = interrupt_after_first_result(cmd, tmp_path, tmp_path / "runs")
    try:
        assert proc.returncode == 130, err
        assert "Traceback" not in err
        assert 1 <= cached_count(tmp_path / "runs") < 400
        deadline = time.monotonic() + 600
        while True:  # the figure process went with its job
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            assert time.monotonic() < deadline, "a process of the run outlived it"
            time.sleep(0.2)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    con = sqlite3.connect(tmp_path / "runs" / "mlflow.db")
    try:
        assert con.execute("SELECT status FROM runs").fetchall() == [("KILLED",)]  # the case run, closed
    finally:
        con.close()


@pytest.mark.integration  # whole sweeps in worker processes, MLflow imported in each (docs/testing.md)
def test_a_joblib_multirun_with_figures_ends_and_logs_every_fig4(tmp_path):
    # the loky workers draw their figures themselves (no idle core for a helper there)
    import os
    import subprocess

    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    cmd = [*TBEXP, "-m", "case=case1,case2", *SMALL, "case.angles_deg=[3.3,8.6]",
           "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"runs_dir={tmp_path / 'runs'}"]
    out = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    pngs = sorted(p.name for p in (tmp_path / "runs" / "mlartifacts").rglob("fig4_*.png"))
    assert pngs == ["fig4_case1.png", "fig4_case2.png", "fig4_comparison.png"]


def test_the_figure_process_stops_before_a_multiprocessing_child_joins_it_at_exit():
    # a multiprocessing child (as a joblib/loky worker) joins its children at exit before the
    # interpreter stops a process pool; the figure process must be stopped first (it hung there once)
    import multiprocessing

    def child():
        fp = figure_process()
        fp.start(90)
        assert fp.submit("tb_energy", 90, **DATA).result() is not None

    p = multiprocessing.get_context("fork").Process(target=child)
    p.start()
    p.join(600)
    assert p.exitcode == 0
