"""Static checks: ``ruff check`` and ``mypy`` over all of tbexp, and the pre-commit hooks that run them.

Both are configured in pyproject.toml: ruff selects F, B, C901 (complexity at most 15), I
(import order), UP (pyupgrade), SIM and C4; mypy checks every module of ``tbexp`` and
types ``tbexp.signal``, ``tbexp.model`` and ``tbexp.record`` in full (every function
annotated, no ``Any`` returned). The commands here are the ones ``.pre-commit-config.yaml``
runs (a test compares them), so a contributor's commit meets the same checks as CI.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]

#: what the lint tier runs (``python -m`` each); .pre-commit-config.yaml's hooks run the same
RUFF = ("ruff", "check", "--output-format", "concise", "tbexp", "tests", "tools", "benchmarks")
MYPY = ("mypy",)

#: the functions above the complexity bound (15) that predate it, each marked noqa (C901)
#: in its source ("package: function"). The list only shrinks: a function made simpler is
#: deleted from it, and a new one above 15 fails the check instead of joining it.
COMPLEX_KNOWN = {
    "tbexp/model: solve",  # _fast_kernel: one compiled event loop (numba compiles it whole)
    "tbexp/model: solve_exact",
    "tbexp/model: solve_general",
    "tbexp/experiment: job_log",
    "tbexp/experiment: why_not",
    "tbexp/sources: read_csv_record",
    "tbexp/sources: scan",
    "tbexp/sources: render_video",
    "tbexp/sources: _fill_holes_flat",
    "tbexp/sources: _component8",
    "tbexp/sources: closed_filled",
    "tbexp/sources: median_background",
    "tbexp/sources: lk_texture",
    "tbexp/sources: record_from_track",
    "tbexp/sources: camera_motion",
    "tbexp/sources: track_point",
    "tbexp/sources: track_auto",
    "benchmarks: main",  # bench_video: one report, section by section
}


def _run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def _python_files(top: str) -> set[str]:
    return {str(p.relative_to(ROOT)) for p in (ROOT / top).rglob("*.py")
            if "conf" not in p.relative_to(ROOT / top).parts[:1] and "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def mypy_run() -> subprocess.CompletedProcess:
    proc = _run(*MYPY)
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr  # 2: mypy itself failed
    return proc


def test_ruff_finds_nothing():
    proc = _run(*RUFF)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_ruff_reads_every_module_of_tbexp():
    proc = _run("ruff", "check", "--show-files", "tbexp")
    shown = {str(Path(line.strip()).relative_to(ROOT)) for line in proc.stdout.splitlines()
             if line.strip().endswith(".py")}
    missing = _python_files("tbexp") - shown
    assert not missing, f"ruff does not read: {sorted(missing)}"


def test_mypy_finds_nothing(mypy_run):
    findings = [line for line in mypy_run.stdout.splitlines() if ": error:" in line]
    assert not findings, "\n".join(findings)


def test_mypy_reads_every_module_of_tbexp(mypy_run):
    # "Success: no issues found in N source files" or "Found E errors in F files (checked N source files)"
    counted = re.search(r"(?:in|checked) (\d+) source files?", mypy_run.stdout)
    assert counted, mypy_run.stdout[-2000:]
    assert int(counted.group(1)) == len(_python_files("tbexp")), mypy_run.stdout[-2000:]


def test_the_science_layer_and_the_record_are_typed_in_full():
    overrides = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["overrides"]
    strict = [o for o in overrides if o.get("disallow_untyped_defs")]
    assert strict, "no [[tool.mypy.overrides]] with disallow_untyped_defs"
    modules = {m for o in strict for m in o["module"]}
    assert {"tbexp.signal.*", "tbexp.model.*", "tbexp.record"} <= modules
    assert all(o.get("disallow_incomplete_defs") for o in strict)


def _complex_functions(*noqa: str) -> set[str]:
    """``"package: function"`` for each function above the complexity bound (``--ignore-noqa``: also the marked ones)."""
    proc = _run("ruff", "check", "--output-format", "concise", "--select", "C901", *noqa, "tbexp", "tests", "tools",
                "benchmarks")
    found = set()
    for line in proc.stdout.splitlines():
        match = re.match(r"(?P<path>[^:]+):\d+:\d+: C901 `(?P<name>[^`]+)` is too complex", line)
        if match:
            parts = Path(match["path"]).parts
            found.add(f"{'/'.join(parts[:2]) if parts[0] == 'tbexp' and len(parts) > 2 else parts[0]}: {match['name']}")
    return found


def test_only_the_known_functions_are_above_the_complexity_bound():
    found = _complex_functions("--ignore-noqa")
    assert not found - COMPLEX_KNOWN, f"above complexity 15 (split them): {sorted(found - COMPLEX_KNOWN)}"
    assert not COMPLEX_KNOWN - found, f"no longer above 15: delete from COMPLEX_KNOWN: {sorted(COMPLEX_KNOWN - found)}"


def _hooks() -> dict[str, dict]:
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    return {hook["id"]: hook for repo in config["repos"] for hook in repo["hooks"]}


def _hook_command(hook: dict) -> tuple[str, ...]:
    words = shlex.split(hook["entry"]) + list(hook.get("args", []))
    assert words[:2] == ["python", "-m"], f"{hook['id']}: run the venv's tool as `python -m` ({hook['entry']})"
    return tuple(words[2:])


def test_pre_commit_runs_the_lint_tiers_commands():
    hooks = _hooks()
    for hook_id, command in (("ruff", RUFF), ("mypy", MYPY)):
        hook = hooks[hook_id]
        assert _hook_command(hook) == command, hook_id
        assert hook["language"] in ("system", "unsupported"), f"{hook_id}: the venv's tool, no download"
        assert hook.get("pass_filenames") is False, f"{hook_id}: the whole tree, as the test checks it"


def test_pre_commit_hooks_need_no_network():
    config = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    assert {repo["repo"] for repo in config["repos"]} <= {"local", "meta"}


@pytest.mark.integration
def test_pre_commit_passes_on_a_clean_checkout(tmp_path):
    if shutil.which("git") is None:
        pytest.skip("no git")
    checkout = tmp_path / "checkout"
    subprocess.run(["git", "clone", "--quiet", "--no-hardlinks", str(ROOT), str(checkout)], check=True, timeout=300)
    env = dict(os.environ, PRE_COMMIT_HOME=str(tmp_path / "pre-commit-home"),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([sys.executable, "-m", "pre_commit", "run", "--all-files", "--show-diff-on-failure"],
                          cwd=checkout, env=env, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
