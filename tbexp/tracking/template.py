"""A new SQLite MLflow store in a tenth of a second: a copy of an empty one MLflow made.

MLflow creates a SQLite store by running every Alembic migration of its schema: seconds
(``benchmarks/bench_sweeps.py`` prints both times; docs/performance.md). The result depends
only on the MLflow version, so tbexp lets MLflow create one empty store per version, keeps
it in the user's cache (``$XDG_CACHE_HOME/tbexp`` or ``~/.cache/tbexp``:
``mlflow-<version>-empty.db``) and copies it for every new store. The copy is then exactly
what MLflow would have made, except for the artifact location of MLflow's ``Default``
experiment, which is set to what MLflow would have chosen (``./mlruns/0`` resolved against
the current directory). When no cache folder is writable, or the template is not a store
MLflow made, tbexp lets MLflow create the store as before.

Examples
--------
>>> import pathlib
>>> from tbexp.tracking.template import template_path
>>> template_path(pathlib.Path("/cache")).name.startswith("mlflow-")
True
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sqlite3
import tempfile
import time
from pathlib import Path

__all__ = ["seed_store", "create_store", "template_path", "TEMPLATE_ENV"]

#: set to a folder to keep the templates elsewhere, or to ``off`` to let MLflow create every store
TEMPLATE_ENV = "TBEXP_STORE_TEMPLATE_DIR"


def _cache_dir() -> Path | None:
    env = os.environ.get(TEMPLATE_ENV)
    if env:
        return None if env.lower() in ("off", "0", "false", "no") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tbexp"


def template_path(template_dir: Path | None = None) -> Path | None:
    """Where the empty store of the installed MLflow version is kept (``None``: templates are off).

    Parameters
    ----------
    template_dir : pathlib.Path, optional
        The folder of the templates (default: ``$TBEXP_STORE_TEMPLATE_DIR``, else the user cache).

    Returns
    -------
    pathlib.Path or None
        ``<folder>/mlflow-<version>-empty.db``.
    """
    from importlib.metadata import version

    d = template_dir if template_dir is not None else _cache_dir()
    return None if d is None else d / f"mlflow-{version('mlflow')}-empty.db"


def _is_empty_store(db: Path) -> bool:
    """An MLflow schema (Alembic-versioned) holding only the ``Default`` experiment and no run."""
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            (version,) = con.execute("SELECT version_num FROM alembic_version").fetchone()
            exps = con.execute("SELECT experiment_id, name FROM experiments").fetchall()
            (runs,) = con.execute("SELECT COUNT(*) FROM runs").fetchone()
        finally:
            con.close()
    except (sqlite3.Error, TypeError, ValueError):
        return False
    return bool(version) and exps == [(0, "Default")] and runs == 0


def _make_template(path: Path) -> bool:
    """Let MLflow create an empty store and keep it at ``path`` (atomically)."""
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=".tbexp-template-", dir=path.parent))
    except OSError:
        return False
    try:
        db = work / "mlflow.db"
        store = SqlAlchemyStore(f"sqlite:///{db}", str(work / "mlruns"))
        store.engine.dispose()
        if not _is_empty_store(db):
            return False
        os.replace(db, path)  # a concurrent maker's identical file may be replaced: harmless
        return True
    except OSError:
        return False
    finally:
        shutil.rmtree(work, ignore_errors=True)


def seed_store(db: str | Path, *, template_dir: Path | None = None) -> bool:
    """Create the new SQLite store ``db`` from the template (made on first use); whether it did.

    Never overwrites an existing file: when ``db`` exists already (another process created
    it first), nothing is done.

    Parameters
    ----------
    db : str or pathlib.Path
        The store's file (``<runs_dir>/mlflow.db``); its folder must exist.
    template_dir : pathlib.Path, optional
        The folder of the templates (see :func:`template_path`).

    Returns
    -------
    bool
        True when ``db`` now is a copy of the template; False when MLflow has to create it
        (templates off, no writable cache folder, or ``db`` exists).
    """
    db = Path(db)
    if db.exists():
        return False
    tpl = template_path(template_dir)
    if tpl is None:
        return False
    if not (tpl.exists() and _is_empty_store(tpl)) and not _make_template(tpl):
        return False
    tmp = db.with_name(f".{db.name}.seed-{os.getpid()}")
    try:
        shutil.copyfile(tpl, tmp)
        con = sqlite3.connect(tmp)
        try:  # what MLflow sets when it creates the store here: ./mlruns/0 of the current directory, now
            from mlflow.utils.uri import append_to_uri_path, resolve_uri_if_local

            now = int(time.time() * 1000)
            con.execute("UPDATE experiments SET artifact_location = ?, creation_time = ?, last_update_time = ? "
                        "WHERE experiment_id = 0", (append_to_uri_path(resolve_uri_if_local("./mlruns"), "0"), now, now))
            con.commit()
        finally:
            con.close()
        os.link(tmp, db)  # fails if db appeared meanwhile: the other process's store stands
        return True
    except (OSError, sqlite3.Error):
        return False
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def create_store(db: str | Path) -> None:
    """Create the new SQLite store ``db`` atomically: complete (a copy of the template, or made by
    MLflow in a folder beside it, then linked into place) or not at all.

    MLflow creating a store in place leaves a half-made file when the disk fills meanwhile (a
    ``_alembic_tmp_*`` table, or a file refused as not a store); here a failure leaves nothing.
    An existing ``db`` is left alone.

    Parameters
    ----------
    db : str or pathlib.Path
        The store's file; its folder must exist.

    Raises
    ------
    tbexp.errors.StoreError
        When it cannot be created (a full disk, a read-only folder), naming it.
    """
    from ..errors import StoreError

    db = Path(db)
    if db.exists() or seed_store(db):
        return
    try:
        work = Path(tempfile.mkdtemp(prefix=f".{db.name}.new-", dir=db.parent))
    except OSError as exc:
        raise StoreError(f"cannot create the MLflow store {db}: {exc.strerror or exc}; nothing was run") from None
    try:
        from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

        new = work / "mlflow.db"
        store = SqlAlchemyStore(f"sqlite:///{new}", str(work / "mlruns"))
        store.engine.dispose()
        con = sqlite3.connect(new)
        try:  # the Default experiment's artifacts where MLflow puts them for a store made in place
            from mlflow.utils.uri import append_to_uri_path, resolve_uri_if_local

            con.execute("UPDATE experiments SET artifact_location = ? WHERE experiment_id = 0",
                        (append_to_uri_path(resolve_uri_if_local("./mlruns"), "0"),))
            con.commit()
        finally:
            con.close()
        os.link(new, db)
    except FileExistsError:  # another process created it meanwhile: its store stands
        pass
    except Exception as exc:  # noqa: BLE001 - MLflow wraps sqlite3/sqlalchemy errors (a full disk among them)
        reason = str(exc).splitlines()[0][:300] if str(exc) else type(exc).__name__
        raise StoreError(f"cannot create the MLflow store {db}: {reason}; nothing was left behind "
                         "(free space or choose another runs_dir=…, then rerun)") from None
    finally:
        shutil.rmtree(work, ignore_errors=True)
