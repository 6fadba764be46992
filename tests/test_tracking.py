"""The tracking layer: plain data in, MLflow runs out, in a few store transactions, never left RUNNING."""

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import sqlalchemy.orm

from tbexp.tracking import JobLog, NullTracker, RunLog
from tbexp.tracking.identification import log_identification
from tbexp.tracking.mlflow_tracker import MlflowTracker, Tracker


def _store(tmp_path, name="s"):
    return f"sqlite:///{tmp_path / name / 'mlflow.db'}"


def _job(n_tests=6):
    root = RunLog("case", "case2 restitution=0.5", tags={"tbexp.kind": "case", "case": "case2"},
                  params={"case.barrier.restitution": "0.5"}, metrics={"tests": n_tests},
                  series={"fig4/bandwidth": [(330, 0.25), (860, 0.53)]}, start_time=1000.0, end_time=1012.5,
                  artifacts={"angles.csv": "a,b\n1,2\n"})
    runs = [root]
    for i in range(n_tests):
        runs.append(RunLog(f"t{i}", f"test {i}", parent="case", tags={"tbexp.kind": "test", "repeat": i + 1},
                           metrics={"bandwidth": 0.1 * i, "nan_metric": float("nan")}, start_time=1000.0,
                           end_time=1000.5 + i, status="FAILED" if i == 0 else "FINISHED"))
    return JobLog("key-1", runs)


def _snapshot(tr, exp_id):
    out = {}
    for r in tr.client.search_runs([exp_id], max_results=1000):
        tags = {k: v for k, v in sorted(r.data.tags.items()) if k not in ("mlflow.parentRunId",) and not k.startswith("mlflow.source")}
        hist = {k: sorted((m.step, m.value) for m in tr.client.get_metric_history(r.info.run_id, k)) for k in r.data.metrics}
        parent = r.data.tags.get("mlflow.parentRunId")
        out[r.info.run_name] = (tags, dict(sorted(r.data.params.items())), dict(sorted(r.data.metrics.items())), hist, r.info.status, r.info.start_time,
                                r.info.end_time, parent is not None)
    return out


def test_the_one_transaction_sqlite_path_writes_what_the_public_api_writes(tmp_path):
    bulk = MlflowTracker(_store(tmp_path, "bulk"), "e")
    bulk.log_job(_job())
    api = MlflowTracker(_store(tmp_path, "api"), "e")
    from tbexp.tracking import mlflow_tracker

    orig = mlflow_tracker.supports_bulk
    mlflow_tracker.supports_bulk = lambda store: False
    try:
        api.log_job(_job())
    finally:
        mlflow_tracker.supports_bulk = orig
    a, b = _snapshot(bulk, bulk.experiment_id), _snapshot(api, api.experiment_id)
    assert a.keys() == b.keys() and len(a) == 7
    for name in a:
        assert repr(a[name]) == repr(b[name]), name  # repr: NaN equals NaN
    assert a["test 0"][4] == "FAILED" and a["case2 restitution=0.5"][3]["fig4/bandwidth"] == [(330, 0.25), (860, 0.53)]
    assert a["case2 restitution=0.5"][5] == 1_000_000 and a["case2 restitution=0.5"][6] == 1_012_500


def _tables(db: Path) -> dict:
    """Every row a job wrote, run ids replaced by run names, times of writing left out."""
    import sqlite3

    con = sqlite3.connect(db)
    try:
        names = dict(con.execute("SELECT run_uuid, name FROM runs"))
        # (source_type, source_name, user_id: MLflow's deprecated columns, which create_run leaves at their
        # defaults; the bulk path fills them from the tags)
        out = {"runs": sorted(con.execute(
            "SELECT name, entry_point_name, status, start_time, end_time, deleted_time, lifecycle_stage, "
            "experiment_id FROM runs"))}
        for table, cols in (("tags", "key, value"), ("params", "key, value"),
                            ("metrics", "key, value, step, is_nan"), ("latest_metrics", "key, value, step, is_nan")):
            rows = con.execute(f"SELECT run_uuid, {cols} FROM {table}")
            out[table] = sorted(repr((names[r[0]], *(names.get(x, x) for x in r[1:]))) for r in rows
                                if table != "tags" or not r[1].startswith("mlflow.source"))
        out["artifact_uri"] = sorted(u.endswith(f"/{rid}/artifacts")
                                     for rid, u in con.execute("SELECT run_uuid, artifact_uri FROM runs"))
    finally:
        con.close()
    return out


def test_the_bulk_insert_writes_mlflows_own_rows_latest_metrics_and_artifacts(tmp_path):
    job = _job(n_tests=3)
    job.runs[1].series = {"s": [(2, 1.0), (5, float("inf")), (5, -1.0), (3, 9.0)], "n": [(1, float("nan"))]}
    job.runs[2].metrics["big"] = float("-inf")
    job.runs[2].artifacts = {"tests.csv": "x\n1\n", "sub/note.txt": "n"}
    trackers = {}
    for name, bulk in (("bulk", True), ("api", False)):
        tr = trackers[name] = MlflowTracker(_store(tmp_path, name), "e")
        from tbexp.tracking import mlflow_tracker

        orig = mlflow_tracker.supports_bulk
        if not bulk:
            mlflow_tracker.supports_bulk = lambda store: False
        try:
            tr.log_job(job)
        finally:
            mlflow_tracker.supports_bulk = orig
    a, b = (_tables(tmp_path / n / "mlflow.db") for n in ("bulk", "api"))
    assert a == b and all(a["artifact_uri"])
    assert "('test 0', 's', 1.7976931348623157e+308, 5, 0)" in a["latest_metrics"]  # inf: MLflow's max float
    for tr in trackers.values():
        rid = tr.client.search_runs([tr.experiment_id], "attributes.run_name = 'test 1'")[0].info.run_id
        assert sorted(f.path for f in tr.client.list_artifacts(rid)) == ["sub", "tests.csv"]
        assert tr.client.download_artifacts(rid, "sub/note.txt", str(tmp_path / "dl")).endswith("note.txt")


def test_a_job_of_many_runs_costs_a_few_store_transactions(tmp_path, monkeypatch):
    tr = MlflowTracker(_store(tmp_path), "e")
    commits = []
    orig = sqlalchemy.orm.Session.commit
    monkeypatch.setattr(sqlalchemy.orm.Session, "commit", lambda self, *a, **k: (commits.append(1), orig(self, *a, **k))[1])
    tr.log_job(_job(n_tests=80))
    assert len(tr.client.search_runs([tr.experiment_id], max_results=1000)) == 81
    assert len(commits) <= 12  # one for the runs, the rest: the root's artifacts, the complete tag, reads


def test_a_complete_job_is_found_and_not_logged_twice(tmp_path):
    tr = MlflowTracker(_store(tmp_path), "e")
    first = tr.log_job(_job())
    assert tr.log_job(_job()) == first
    assert len(tr.client.search_runs([tr.experiment_id])) == 7


@pytest.mark.parametrize("exc, status", [(None, "FINISHED"), (ValueError("bad"), "FAILED"),
                                         (KeyboardInterrupt(), "KILLED")])
def test_a_run_context_closes_the_run_with_the_status_of_what_happened(tmp_path, exc, status):
    tr = MlflowTracker(_store(tmp_path), "e")
    with pytest.raises(type(exc)) if exc else _nothing(), tr.run("r", {"k": "v"}) as run:
        rid = run.run_id
        if exc:
            raise exc
    got = tr.client.get_run(rid)
    assert got.info.status == status
    if status == "FAILED":
        assert got.data.tags["tbexp.error"] == "ValueError: bad"


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


@pytest.mark.integration  # a signal test: a child process with MLflow, killed (docs/testing.md)
def test_sigterm_inside_a_run_closes_it_killed(tmp_path):
    uri = _store(tmp_path)
    code = textwrap.dedent(f"""
        import os, signal, sys, time
        from tbexp.tracking.base import sigterm_as_interrupt
        from tbexp.tracking.mlflow_tracker import MlflowTracker
        tr = MlflowTracker({uri!r}, "e")
        with sigterm_as_interrupt():
            with tr.run("r", {{}}) as run:
                print(run.run_id, flush=True)
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(60)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode != 0 and "KeyboardInterrupt" in out.stderr
    rid = out.stdout.split()[0]
    assert MlflowTracker(uri, "e").client.get_run(rid).info.status == "KILLED"


def test_the_null_tracker_accepts_every_call_and_logs_nothing():
    tr = NullTracker()
    with tr.run("r", {"a": 1}) as run:
        run.log(metrics={"x": 1.0})
        run.log_artifacts({"a.txt": "x"})
    assert tr.log_job(_job()) is None and tr.find_job("k", None) is None and not tr.enabled


def test_an_experiment_opens_in_the_machine_learning_view_with_a_description(tmp_path):
    tr = MlflowTracker(_store(tmp_path), "e", description="what this study is")
    exp = tr.client.get_experiment(tr.experiment_id)
    assert exp.tags["mlflow.experimentKind"] == "custom_model_development"
    assert exp.tags["mlflow.note.content"] == "what this study is"


def test_the_tracking_package_imports_nothing_of_the_experiment_layer():
    root = Path(__file__).resolve().parents[1] / "tbexp" / "tracking"
    for f in root.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom):
                mod = ("." * node.level) + (node.module or "")
                assert "experiment" not in mod, f"{f.name} imports {mod}"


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


def test_an_mlflow_without_the_private_pieces_logs_through_the_public_client(tmp_path, monkeypatch):
    # the one adapter to MLflow's private API (tracking/bulk.py) says no when a piece is gone,
    # and the job goes through the public client: the same runs
    from tbexp.tracking import bulk

    ref = MlflowTracker(_store(tmp_path, "ref"), "e")
    assert bulk.supports_bulk(bulk.tracking_store(ref.client))  # this MLflow has them: one transaction
    ref.log_job(_job())
    monkeypatch.setattr(bulk, "_private_api", lambda: None)
    assert not bulk.supports_bulk(bulk.tracking_store(ref.client))
    public = MlflowTracker(_store(tmp_path, "public"), "e")
    public.log_job(_job())
    a, b = _snapshot(ref, ref.experiment_id), _snapshot(public, public.experiment_id)
    assert a.keys() == b.keys() and len(a) == 7
    for name in a:
        assert repr(a[name]) == repr(b[name]), name
