"""New SQLite stores copied from an empty store MLflow made (tbexp.tracking.template)."""

from __future__ import annotations

import os
import sqlite3

from tbexp.tracking.template import seed_store, template_path


def _experiments(db):
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT experiment_id, name, artifact_location FROM experiments").fetchall()
    finally:
        con.close()


def test_a_seeded_store_is_what_mlflow_makes_with_its_default_experiment_here(tmp_path, monkeypatch):
    from mlflow.tracking import MlflowClient

    monkeypatch.chdir(tmp_path)
    tpl_dir = tmp_path / "templates"
    made = tmp_path / "made" / "mlflow.db"
    made.parent.mkdir()
    MlflowClient(tracking_uri=f"sqlite:///{made}").search_experiments()  # MLflow's own new store
    seeded = tmp_path / "seeded" / "mlflow.db"
    seeded.parent.mkdir()
    assert seed_store(seeded, template_dir=tpl_dir)
    assert template_path(tpl_dir).is_file()

    def schema(db):
        # MLflow's own migrations order a table's constraints differently from one run to the next:
        # compare each CREATE statement as the set of its lines
        con = sqlite3.connect(db)
        try:
            objects = sorted((t, n, tuple(sorted(line.strip().rstrip(",") for line in (sql or "").splitlines())))
                             for t, n, sql in con.execute("SELECT type, name, sql FROM sqlite_master"))
            return objects, con.execute("SELECT version_num FROM alembic_version").fetchall()
        finally:
            con.close()

    assert schema(seeded) == schema(made)
    assert _experiments(seeded) == _experiments(made) == [(0, "Default", str(tmp_path / "mlruns" / "0"))]
    client = MlflowClient(tracking_uri=f"sqlite:///{seeded}")
    exp = client.create_experiment("x")
    run = client.create_run(exp)
    client.log_metric(run.info.run_id, "m", 1.5)
    assert client.get_run(run.info.run_id).data.metrics == {"m": 1.5}


def test_an_existing_store_is_never_overwritten(tmp_path):
    db = tmp_path / "mlflow.db"
    db.write_bytes(b"not mine to replace")
    assert not seed_store(db, template_dir=tmp_path / "templates")
    assert db.read_bytes() == b"not mine to replace"


def test_templates_off_leave_the_store_to_mlflow(tmp_path, monkeypatch):
    monkeypatch.setenv("TBEXP_STORE_TEMPLATE_DIR", "off")
    assert template_path() is None
    assert not seed_store(tmp_path / "mlflow.db")
    assert not (tmp_path / "mlflow.db").exists()


def test_a_template_that_is_not_an_empty_mlflow_store_is_remade(tmp_path):
    tpl_dir = tmp_path / "templates"
    tpl_dir.mkdir()
    bad = template_path(tpl_dir)
    con = sqlite3.connect(bad)
    con.execute("CREATE TABLE experiments (experiment_id INTEGER, name TEXT)")
    con.commit()
    con.close()
    db = tmp_path / "mlflow.db"
    assert seed_store(db, template_dir=tpl_dir)
    assert [e[:2] for e in _experiments(db)] == [(0, "Default")]
    assert [e[:2] for e in _experiments(bad)] == [(0, "Default")]  # the template was replaced
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".mlflow.db.seed")]
    assert os.listdir(tpl_dir) == [bad.name]
