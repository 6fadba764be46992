"""Static checks: ``ruff check tbexp`` (F, B, C901) and ``mypy`` (tbexp.signal, tbexp.model, tbexp.record).

Both are configured in pyproject.toml. The whole-tree checks are marked xfail(strict=True)
while findings remain in modules of other parts of the project (listed in the reason):
once they are fixed the checks pass, strict xfail reports it, and the marker goes. The
modules of this part (packaging, cases, record, paper, identify) are checked without a marker.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
OWN = ["tbexp/model/cases.py", "tbexp/model/apparatus.py", "tbexp/record.py", "tbexp/signal/_fitting.py",
       "tbexp/paper", "tbexp/identify", "tbexp/__init__.py", "tbexp/errors.py"]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


def _ruff(*paths: str) -> tuple[int, str]:
    proc = _run("ruff", "check", "--output-format", "concise", *paths)
    return proc.returncode, proc.stdout + proc.stderr


def _mypy_findings() -> list[str]:
    proc = _run("mypy")
    assert proc.returncode in (0, 1), proc.stdout + proc.stderr  # 2: mypy itself failed
    return [line for line in proc.stdout.splitlines() if ": error:" in line]


def test_ruff_finds_nothing_in_this_parts_modules():
    rc, out = _ruff(*OWN)
    assert rc == 0, out


def test_ruff_finds_nothing():
    rc, out = _ruff("tbexp")
    assert rc == 0, out


def test_mypy_finds_nothing_in_this_parts_modules():
    own = [line for line in _mypy_findings() if line.startswith(tuple(OWN))]
    assert not own, "\n".join(own)


def test_mypy_finds_nothing():
    findings = _mypy_findings()
    assert not findings, "\n".join(findings)
