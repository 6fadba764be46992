"""Names that become paths: validated or slugged; nothing is written outside runs_dir."""

import os
import subprocess
from pathlib import Path

import pytest
from helpers import TBEXP, compose_cfg

from tbexp.errors import ConfigError
from tbexp.experiment.cache.results import ResultStore, TestResult
from tbexp.experiment.run.execute import _safe_figure_names
from tbexp.experiment.run.study import prepare


@pytest.mark.parametrize("override", ["case.name=../../x", "case.name=/etc/x", "case.name=a/b", "study=../up",
                                      "tracking.experiment=a/../b", "case.name=..", "study=with space"])
def test_a_name_that_would_escape_its_folder_is_rejected(override, tmp_path):
    with pytest.raises(ConfigError, match=r"must match \[A-Za-z0-9_.-\]\+ without '\.\.'"):
        prepare(compose_cfg([override], runs_dir=tmp_path / "runs"))


def _files(root: Path, skip: Path) -> set[Path]:
    return {p for p in root.rglob("*") if skip not in p.parents and p != skip}


def test_a_hostile_multirun_writes_nothing_outside_runs_dir(tmp_path):
    """The issue's repro: case.name=../../x crashed in a temp dir and made folders outside runs_dir."""
    work = tmp_path / "a" / "b" / "c"
    work.mkdir(parents=True)
    runs = work / "runs"
    absolute = tmp_path / "absolute_target"
    before = _files(tmp_path, runs)
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    out = subprocess.run(
        [*TBEXP, "-m", f"case.name=../../x,{absolute},a/../../../../../../../../y", "repeats=1",
         "source.duration=10", "progress=false", f"runs_dir={runs}"],
        cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode != 0
    assert "case.name = '../../x'" in out.stderr
    assert _files(tmp_path, runs) == before  # nothing new anywhere but under runs_dir
    assert not absolute.exists()
    assert not list(runs.glob("cache/tests/*/*/result.json"))
    assert not (runs / "mlflow.db").exists()  # every job was validated before the sweep run was created
    assert "job 1 (case.name=" in out.stderr and "job 2 (case.name=" in out.stderr  # all bad jobs listed


def test_the_sweep_subdir_is_the_job_number_only(tmp_path):
    from omegaconf import OmegaConf

    from tbexp.model.cases import conf_dir

    cfg = OmegaConf.load(conf_dir() / "config.yaml")
    assert OmegaConf.to_container(cfg.hydra.sweep)["subdir"] == "${hydra.job.num}"  # no override value in it


def test_a_figure_name_with_separators_is_slugged_and_the_original_kept():
    res = TestResult("case2", 8.6, 0, key="k", figures={"../../evil.png": b"x", "fig3": b"y"})
    figs = _safe_figure_names(res)
    assert set(figs) == {"evil.png", "fig3"}
    assert res.info["figure_name.evil.png"] == "../../evil.png"


def test_the_result_store_never_builds_a_path_from_a_figure_name(tmp_path):
    store = ResultStore(tmp_path / "cache" / "tests")
    r = TestResult("case2", 8.6, 0, key="ab" * 16, figures={"../../../escaped": b"\x89PNG"})
    store.put(r)
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert all(str(p).startswith(f"cache/tests/ab/{'ab' * 16}/") for p in written)
    assert store.get(r.key).figures == {"../../../escaped": b"\x89PNG"}
