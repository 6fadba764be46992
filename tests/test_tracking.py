"""The tracker keeps artifacts next to its SQLite store, never in the working directory."""

import os

from tbexp.tracking.identification import log_identification
from tbexp.tracking.mlflow_tracker import Tracker


def test_artifacts_live_next_to_the_sqlite_store_not_in_the_working_directory(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    store = tmp_path / "store"
    tr = Tracker(f"sqlite:///{store / 'mlflow.db'}", "artifacts-test")
    rid = tr.start_run("r", {})
    tr.log_text(rid, "hello", "note.txt")
    tr.finish(rid)
    assert (store / "mlartifacts" / "artifacts-test").is_dir()
    assert os.listdir(work) == []


def test_an_identification_run_logs_through_the_tracker(tmp_path, monkeypatch):
    import numpy as np

    import tbexp
    from tbexp.identify import identify

    monkeypatch.chdir(tmp_path)
    rec = tbexp.simulate("case1", 6.0, duration=60.0)
    rng = np.random.default_rng(0)
    rec = rec.replace(theta=rec.theta + np.radians(0.005) * rng.standard_normal(rec.t.size))
    uri = f"sqlite:///{tmp_path / 'runs' / 'mlflow.db'}"
    rid = log_identification(identify(rec), tracking_uri=uri)
    run = Tracker(uri, "identification").client.get_run(rid)
    assert run.info.status == "FINISHED"
    assert abs(run.data.metrics["omega0"] / 2.8247 - 1) < 5e-4
    assert not (tmp_path / "mlruns").exists()
