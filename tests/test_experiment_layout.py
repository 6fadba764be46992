"""The shape of tbexp.experiment: four subpackages in one order, small modules, a public face."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_layers import _import_graph

PKG = Path(__file__).resolve().parents[1] / "tbexp"
EXPERIMENT = PKG / "experiment"

#: each subpackage imports only those before it
ORDER = ("config", "cache", "run", "jobs")
MAX_LINES = 450


def _sub(module: str) -> str | None:
    parts = module.split(".")
    return parts[2] if len(parts) > 3 and parts[:2] == ["tbexp", "experiment"] else None


def test_experiment_is_its_subpackages():
    flat = sorted(p.name for p in EXPERIMENT.glob("*.py") if p.name != "__init__.py")
    assert flat == []
    assert sorted(p.name for p in EXPERIMENT.iterdir() if p.is_dir() and p.name != "__pycache__") == sorted(ORDER)


def test_each_subpackage_imports_only_those_before_it():
    bad = []
    for module, targets in _import_graph(PKG).items():
        src = _sub(module)
        if src is None:
            continue
        for t in targets:
            dst = _sub(t)
            if t == "tbexp.experiment" or (dst is not None and ORDER.index(dst) > ORDER.index(src)):
                bad.append(f"{module} imports {t}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", sorted(EXPERIMENT.rglob("*.py")), ids=lambda p: str(p.relative_to(PKG)))
def test_no_module_is_over_the_limit(path):
    assert len(path.read_text().splitlines()) <= MAX_LINES


def test_the_face_names_resolve():
    import tbexp.experiment as face

    assert face.__all__
    for name in face.__all__:
        assert getattr(face, name).__name__ == name
    with pytest.raises(AttributeError):
        face.no_such_name  # noqa: B018


def test_tags_shared_with_tracking_are_public():
    import tbexp.tracking as tracking

    for name in ("TAG_JOB_KEY", "TAG_COMPLETE", "TAG_OUTCOME", "TAG_KIND", "TAG_SWEEP_KEY", "TAG_SUMMARY"):
        assert name in tracking.__all__ and isinstance(getattr(tracking, name), str)
    private = [str(p.relative_to(PKG.parent)) for p in EXPERIMENT.rglob("*.py") if "TAG_" in p.read_text()
               and "tracking._mlflow import TAG" in p.read_text()]
    assert not private
