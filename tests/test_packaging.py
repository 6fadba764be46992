"""The built wheel, installed in a fresh venv and run from an empty folder, does the user's commands.

One module-scoped fixture builds the wheel (``python -m build --wheel``) and installs it
into a new venv (its dependencies come from pip's configured indexes and cache, as a user's
install does). Each command then runs from an empty directory, so nothing of the checkout
(``conf/``, ``tbexp/``) can be found by accident: the configs must come from the package.
Measured on the 2-core machine: build 4 s, venv + install ~65 s, the four commands ~45 s.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # a wheel build and a venv install: make test-integration

ROOT = Path(__file__).resolve().parents[1]
BUDGET = 1800  # s, generous: a busy machine, a cold pip cache


def _env(home: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("TBEXP_", "MLFLOW_", "PYTHON"))}
    env["HOME"] = os.environ.get("HOME", str(home))
    env["MPLBACKEND"] = "Agg"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the venv's bin folder, an empty working folder, the environment)."""
    base = tmp_path_factory.mktemp("wheel")
    dist = base / "dist"
    # uv, where the venv running the tests has it (make setup installs it from the lock), builds the
    # isolated build environment and installs the wheel, as it does for make setup: the same
    # packages as pip, in seconds rather than a minute
    uv = shutil.which("uv", path=str(Path(sys.executable).parent))
    installer = ["--installer", "uv"] if uv else []
    built = subprocess.run([sys.executable, "-m", "build", "--wheel", *installer, "--outdir", str(dist), str(ROOT)],
                           check=True, capture_output=True, text=True, timeout=BUDGET)
    (wheel,) = dist.glob("tbexp-*.whl")
    env_dir = base / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    bin_dir = env_dir / "bin"
    env = _env(base)
    # the lock as constraints: the versions CI tested, and no resolution to wait for (the bytecode is
    # written by the commands' first imports: _env leaves out PYTHONDONTWRITEBYTECODE)
    lock = str(ROOT / "requirements" / "lock.txt")
    install = ([uv, "pip", "install", "--quiet", "--python", str(bin_dir / "python")] if uv
               else [str(bin_dir / "python"), "-m", "pip", "install", "--quiet"])
    proc = subprocess.run([*install, "-c", lock, str(wheel)], capture_output=True, text=True, timeout=BUDGET, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    work = base / "empty"
    work.mkdir()
    return bin_dir, work, env, built.stdout + built.stderr


def test_wheel_builds_without_packaging_warnings(installed):
    # setuptools' warnings about our own configuration (package data outside a package, the
    # license table) look like errors to a new user installing the checkout
    log = installed[3]
    assert "BuildBackendWarning" not in log and "would be ignored" not in log, log[-3000:]


def _run(installed, *args: str) -> subprocess.CompletedProcess:
    bin_dir, work, env, _ = installed
    return subprocess.run([str(bin_dir / "tbexp"), *args], cwd=work, capture_output=True, text=True,
                          timeout=BUDGET, env=env)


def test_wheel_ships_the_configs_and_the_version(installed):
    bin_dir, work, env, _ = installed
    code = ("import tbexp, importlib.metadata as m; from tbexp.model.cases import conf_dir, case_names;"
            "print(tbexp.__version__ == m.version('tbexp'), conf_dir(), ' '.join(case_names()))")
    out = subprocess.run([str(bin_dir / "python"), "-c", code], cwd=work, capture_output=True, text=True,
                         timeout=BUDGET, env=env, check=True).stdout.split()
    assert out[0] == "True"
    assert Path(out[1]).is_relative_to(bin_dir.parent) and Path(out[1], "config.yaml").is_file()
    assert {"case1", "case2", "case3"} <= set(out[2:])


def test_wheel_simulate_prints_the_case2_metrics(installed):
    proc = _run(installed, "simulate", "case2", "11.2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [line.split() for line in proc.stdout.splitlines()[1:] if line.strip()]  # name value unit
    metrics = {r[0]: r[1] for r in rows}
    assert int(metrics["n_impacts"]) == 5  # the same number as the checkout's (regression pin)
    assert float(metrics["tb_product_normalized"]) == pytest.approx(0.4204, abs=2e-3)


def test_wheel_analyzers_lists_the_builtins(installed):
    proc = _run(installed, "analyzers")
    assert proc.returncode == 0, proc.stderr[-3000:]
    names = {line.split()[0] for line in proc.stdout.splitlines() if line.strip()}
    assert {"envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts"} <= names


def test_wheel_multirun_logs_both_cases_into_the_launch_folder(installed):
    proc = _run(installed, "-m", "case=case1,case2", "repeats=2")
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = installed[1] / "runs"
    assert (runs / "mlflow.db").is_file()
    assert "case1: 24 tests" in proc.stdout + proc.stderr and "case2: 20 tests" in proc.stdout + proc.stderr


def test_wheel_paper_quick_writes_the_table_and_figures(installed):
    proc = _run(installed, "paper", "--quick", "--out", "paper")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = installed[1] / "paper"
    assert "| Case 3 storage time" in (out / "results.md").read_text()
    assert len(list((out / "figures").glob("*.png"))) == 7
