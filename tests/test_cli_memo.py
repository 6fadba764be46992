"""The rerun memo: an unchanged multirun is answered without running; any change takes the normal path.

Every test runs the real ``tbexp`` command (``python -m tbexp.cli``) in a temporary folder with a
real SQLite MLflow store. ``--debug`` (not part of the memo's key) makes the command say why it
took the normal path and whether it wrote a memo.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import READY_BUDGET, code_tree_lock
from helpers import TBEXP, USER_CASE, subprocess_env
from mlflow.tracking import MlflowClient

from tbexp.cli import memo_candidate
from tbexp.experiment.cache.memo import guess_runs_dir

SWEEP = ["-m", "case=case1,case2", "case.angles_deg=[3.3]", "repeats=2", "source.duration=40",
         "figures.curve_points=2", "progress=false", "tracking.experiment=memo"]
HIT = "nothing changed since"


@pytest.fixture(autouse=True)
def _code_tree_still(request, tmp_path_factory):
    """No other worker touches tbexp's code or installs into .venv while a test of this module runs
    (its sweeps must write a memo); the test that touches a module holds it exclusively."""
    with code_tree_lock(tmp_path_factory, exclusive=request.node.get_closest_marker("touches_code") is not None):
        yield


def tbexp(tmp_path: Path, *extra: str, env: dict | None = None, prog: list[str] | None = None):
    """``tbexp --debug -m ...`` in ``tmp_path`` with the runs folder ``tmp_path/runs``."""
    cmd = [*(prog or TBEXP), "--debug", *SWEEP, f"runs_dir={tmp_path / 'runs'}", *extra]
    return subprocess.run(cmd, cwd=tmp_path, env=subprocess_env(**(env or {})), capture_output=True, text=True,
                          timeout=READY_BUDGET)


def first_run(tmp_path: Path, *extra: str, **kw):
    out = tbexp(tmp_path, *extra, **kw)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "rerun memo written" in out.stderr, out.stderr[-3000:]
    return out


def normal_path(out, reason: str) -> None:
    assert out.returncode == 0, out.stderr[-3000:]
    assert HIT not in out.stdout
    assert f"rerun memo: {reason}" in out.stderr, out.stderr[-3000:]


def run_count(tmp_path: Path) -> int:
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'runs' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("memo")
    return len(client.search_runs([exp.experiment_id], max_results=5000))


#: ``tbexp`` (its ``main``, as the console script calls it) that also prints which heavy packages it imported
HEAVY_PROG = [sys.executable, "-c", "import sys; from tbexp.cli import main; code = main(sys.argv[1:]); "
              "print('HEAVY', sorted({m.split('.')[0] for m in sys.modules} & "
              "{'numpy', 'hydra', 'omegaconf', 'mlflow', 'matplotlib', 'scipy', 'pandas'})); sys.exit(code)"]


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """(folder, output) of one first sweep that wrote a memo: the tests that only rerun it share it.

    A hit changes nothing (it runs no job and writes nothing), so each test can rerun the same sweep.
    """
    d = tmp_path_factory.mktemp("memo")
    with code_tree_lock(tmp_path_factory, exclusive=False):  # set up before the tests' own (autouse) hold
        return d, first_run(d, prog=HEAVY_PROG)


def test_an_unchanged_rerun_prints_the_summary_and_runs_nothing(swept):
    tmp_path, first = swept
    runs = run_count(tmp_path)
    sweeps = sorted((tmp_path / "runs" / "hydra" / "multirun").rglob("multirun.yaml"))
    again = tbexp(tmp_path, prog=HEAVY_PROG)  # the first run's program: the memo's key holds sys.path
    assert again.returncode == 0, again.stderr[-3000:]
    assert HIT in again.stdout
    assert any(line.startswith("  Fig. 4: ") and "workflowType=machine_learning" in line
               for line in first.stdout.splitlines())  # the sweep's MLflow UI links
    for line in first.stdout.splitlines():  # the previous run's tables, MLflow runs and UI links, again
        if line.startswith(("case1: 2 tests", "case2: 2 tests", "MLflow run", "tbexp: sweep summary",
                            "tbexp: MLflow UI at", "  Fig. 4: ", "  angles: ")):
            assert line in again.stdout
    assert run_count(tmp_path) == runs
    assert sorted((tmp_path / "runs" / "hydra" / "multirun").rglob("multirun.yaml")) == sweeps  # no job ran


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_tbexp_rerun_full_takes_the_normal_path_and_logs_nothing_twice(tmp_path):
    first_run(tmp_path)
    runs = run_count(tmp_path)
    full = tbexp(tmp_path, env={"TBEXP_RERUN": "full"})
    assert full.returncode == 0, full.stderr[-3000:]
    assert HIT not in full.stdout and "case1: 2 tests (2 cached, 0 failed)" in full.stdout
    assert run_count(tmp_path) == runs
    assert HIT in tbexp(tmp_path).stdout  # the full rerun wrote a new memo


def test_a_hit_imports_neither_numpy_nor_hydra_nor_mlflow(swept):
    tmp_path, first = swept
    assert "HEAVY [" in first.stdout and "HEAVY []" not in first.stdout  # the first run did import them
    out = tbexp(tmp_path, prog=HEAVY_PROG)
    assert HIT in out.stdout and "HEAVY []" in out.stdout


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_editing_a_case_in_the_config_dir_reruns(tmp_path):
    conf = tmp_path / "myconf"
    (conf / "case").mkdir(parents=True)
    (conf / "case" / "mine.yaml").write_text(USER_CASE)
    ov = ["--config-dir", str(conf), "case=case1,mine"]
    first_run(tmp_path, *ov)
    (conf / "case" / "mine.yaml").write_text(USER_CASE.replace("length: 1.715", "length: 1.716"))
    out = tbexp(tmp_path, *ov)
    normal_path(out, "a config file changed")
    assert "mine: 2 tests (0 cached, 0 failed)" in out.stdout  # the edit reached the job


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_another_override_is_another_command(tmp_path):
    first_run(tmp_path)
    out = tbexp(tmp_path, "seed=1")
    normal_path(out, "no memo")
    assert "case1: 2 tests (0 cached, 0 failed)" in out.stdout


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_a_changed_environment_variable_reruns(tmp_path):
    first_run(tmp_path)
    normal_path(tbexp(tmp_path, env={"TBEXP_SOMETHING": "1"}), "the environment changed")


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_a_deleted_mlflow_store_reruns_and_relogs(tmp_path):
    first_run(tmp_path)
    runs = run_count(tmp_path)
    (tmp_path / "runs" / "mlflow.db").unlink()
    out = tbexp(tmp_path)
    normal_path(out, "the stores changed")
    assert run_count(tmp_path) == runs  # logged again from the cache


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_a_cleared_result_cache_reruns(tmp_path):
    first_run(tmp_path)
    shutil.rmtree(tmp_path / "runs" / "cache")
    out = tbexp(tmp_path)
    normal_path(out, "the stores changed")
    assert "case1: 2 tests (0 cached, 0 failed)" in out.stdout


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_one_removed_cache_entry_reruns(tmp_path):
    first_run(tmp_path)
    entry = next((tmp_path / "runs" / "cache" / "tests").glob("*/*/result.json")).parent
    shutil.rmtree(entry)
    normal_path(tbexp(tmp_path), "the stores changed")


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
@pytest.mark.touches_code
def test_a_touched_figure_module_reruns(tmp_path):
    import tbexp.figures.tb as module

    first_run(tmp_path)
    path = Path(module.__file__)
    st = path.stat()
    try:
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
        normal_path(tbexp(tmp_path), "the code of tbexp or a plugin changed")
    finally:
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_a_sweep_with_a_failed_job_writes_no_memo(tmp_path):
    ov = ["source.duration=40,0.5"]  # a 0.5 s record has too few envelope maxima: its tests fail (exit 3)
    out = tbexp(tmp_path, *ov)
    assert out.returncode == 3, out.stderr[-3000:]
    assert "rerun memo written" not in out.stderr and not list((tmp_path / "runs").glob("memo/*.json"))
    again = tbexp(tmp_path, *ov)
    assert again.returncode == 3 and HIT not in again.stdout
    assert "rerun memo: no memo" in again.stderr


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_the_joblib_launcher_writes_a_memo_and_a_rerun_hits(tmp_path):
    ov = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]
    first_run(tmp_path, *ov)
    assert HIT in tbexp(tmp_path, *ov).stdout


@pytest.mark.integration  # two or more whole sweeps as processes (docs/testing.md)
def test_the_optuna_sweeper_writes_no_memo(tmp_path):
    cmd = [*TBEXP, "--debug", "-m", "+experiment=optimize_case3",
           "hydra.sweeper.n_trials=1", "hydra/launcher=basic", "hydra.sweeper.n_jobs=1",
           f"runs_dir={tmp_path / 'runs'}", "source.duration=40", "case.angles_deg=[3.0,6.0]", "progress=false"]
    out = subprocess.run(cmd, cwd=tmp_path, env=subprocess_env(), capture_output=True, text=True,
                         timeout=READY_BUDGET)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "rerun memo not written: sweeper" in out.stderr
    assert not list((tmp_path / "runs").glob("memo/*.json"))


@pytest.mark.parametrize("args", [
    ["case=case2"],  # one job: not a multirun
    ["-m", "case=case1,case2", "--cfg", "job"],
    ["-m", "case=case1,case2", "-c", "job"],
    ["-m", "case=case1,case2", "--help"],
    ["-m", "case=case1,case2", "hydra.verbose=true"],
])
def test_commands_that_do_something_else_never_look_at_the_memo(args):
    assert not memo_candidate(args)
    assert memo_candidate(["-m", "case=case1,case2"]) and memo_candidate(["--multirun", "case=case1"])


def test_the_runs_folder_is_found_from_the_command_line_alone(tmp_path):
    assert guess_runs_dir(["-m", "case=case1"], str(tmp_path)) == tmp_path.resolve() / "runs"
    assert guess_runs_dir(["runs_dir=out", "runs_dir=r2"], str(tmp_path)) == tmp_path.resolve() / "r2"
    assert guess_runs_dir(["runs_dir=/abs/r"], str(tmp_path)) == Path("/abs/r")
    assert guess_runs_dir(["runs_dir=${oc.env:X}"], str(tmp_path)) is None


def test_a_sweep_over_tracking_stores_writes_no_memo(tmp_path):
    stores = ",".join(f"sqlite:///{tmp_path / 'runs' / name}" for name in ("a.db", "b.db"))
    out = tbexp(tmp_path, f"tracking.uri={stores}")
    assert out.returncode == 0, out.stderr[-3000:]
    assert "rerun memo not written: a job used another runs folder or tracking store" in out.stderr
