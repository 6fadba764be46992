"""The declared dependency ranges: the lowest-versions check pins exactly pyproject's floors,
and the lock satisfies every range pyproject declares."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def _pins(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            out[canonicalize_name(name)] = version
    return out


def _declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in ("test", "cluster", "ui"):
        reqs += [Requirement(r) for r in project["optional-dependencies"][extra]]
    return reqs


def _floor(req: Requirement) -> str | None:
    floors = [s.version for s in req.specifier if s.operator == ">="]
    return floors[0] if floors else None


def test_lowest_versions_are_pyprojects_floors():
    lowest = _pins(ROOT / "requirements" / "lowest.txt")
    core = {canonicalize_name(r.name): r for r in
            (Requirement(d) for d in tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"])}
    assert set(lowest) == set(core), "requirements/lowest.txt pins every core dependency, and only those"
    for name, req in core.items():
        assert _floor(req) == lowest[name], f"{name}: pyproject's floor {_floor(req)}, lowest.txt {lowest[name]}"


def test_lock_satisfies_every_declared_range():
    lock = _pins(ROOT / "requirements" / "lock.txt")
    for req in _declared():
        name = canonicalize_name(req.name)
        assert name in lock, f"{req.name} is declared but not in the lock"
        assert req.specifier.contains(lock[name], prereleases=True), f"lock has {name}=={lock[name]}, pyproject {req}"


def test_lock_pins_exact_versions_only():
    for line in (ROOT / "requirements" / "lock.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            assert re.fullmatch(r"[A-Za-z0-9._-]+==[A-Za-z0-9.+!_-]+", line), line
