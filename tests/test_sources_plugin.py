"""A third-party source gets its own schema node and the same key checks as the built-in ones,
without editing tbexp: registered through the ``tbexp.sources`` entry-point group of an
installed distribution (``tests/fixtures/plugin_sources.py``)."""

from __future__ import annotations

import importlib
import math
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from fixtures.plugin_packages import write_dist_info
from helpers import SMALL, compose_cfg, run_tbexp

from tbexp.errors import ConfigError
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import prepare
from tbexp.sources.registry import registry

TESTS = Path(__file__).resolve().parent
FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false", "case=case2", "case.angles_deg=[8.6]",
                "analyzers.run=[envelope]", "source=damped"]
FAST.remove("source.duration=40")  # the built-in simulated key: not one of this source's


def _site(tmp_path: Path) -> Path:
    site = tmp_path / "site"
    write_dist_info(site, "tbexp-damped", "0.1", {"damped": "fixtures.plugin_sources:DampedSource"},
                    group="tbexp.sources")
    return site


@pytest.fixture
def damped(tmp_path):
    site = _site(tmp_path)
    sys.path.insert(0, str(site))
    importlib.invalidate_caches()
    try:
        with warnings.catch_warnings():
            registry(refresh=True)
            yield site
    finally:
        sys.path.remove(str(site))
        importlib.invalidate_caches()
        registry(refresh=True)


def _tbexp(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return run_tbexp(*args, cwd=cwd, env={"PYTHONPATH": f"{site}:{TESTS}"})


def test_a_plugin_source_is_selected_by_its_group_option_and_takes_its_params(damped, tmp_path):
    study = prepare(compose_cfg(FAST + ["source.omega0=5", "source.decay_rate=0.2"], runs_dir=tmp_path))
    assert type(study.source).__name__ == "DampedSource"
    assert study.source.settings.omega0 == 5.0 and study.source.settings.decay_rate == 0.2
    assert study.cfg["source"] == {"name": "damped", "omega0": 5.0, "decay_rate": 0.2, "rate": 100.0,
                                   "duration": 60.0, "shape": "cos"}


def test_a_plugin_source_runs_with_the_configured_params(damped, tmp_path):
    out = run_study(compose_cfg(FAST + ["source.decay_rate=0.1", "case.angles_deg=[6.0]"], runs_dir=tmp_path))
    assert [r.ok for r in out.results] == [True, True], [r.errors for r in out.results]
    r = out.results[0]
    assert r.info["theta0_actual_deg"] == pytest.approx(6.0, abs=1e-12)
    assert r.info["decay_rate_source"] == 0.1


def test_a_plugin_source_param_enters_the_cache_key(damped, tmp_path):
    a = prepare(compose_cfg(FAST + ["source.decay_rate=0.1"], runs_dir=tmp_path))
    b = prepare(compose_cfg(FAST + ["source.decay_rate=0.2"], runs_dir=tmp_path))
    spec = a.source.tests()[0]
    assert a.test_key(spec) != b.test_key(spec)
    assert a.test_key(spec) == prepare(compose_cfg(FAST + ["source.decay_rate=0.1"], runs_dir=tmp_path)).test_key(spec)


def test_a_misspelt_plugin_source_key_names_the_nearest_valid_key(damped, tmp_path):
    with pytest.raises(ConfigError, match=r"^source\.decay_rat: unknown key \(did you mean 'decay_rate'\?\)$"):
        prepare(compose_cfg(FAST + ["+source.decay_rat=0.2"], runs_dir=tmp_path))


def test_a_plugin_source_check_in_its_dataclass_names_the_key(damped, tmp_path):
    with pytest.raises(ConfigError, match=r"^source\.shape: shape must be 'cos' or 'sin', got 'square'$"):
        prepare(compose_cfg(FAST + ["source.shape=square"], runs_dir=tmp_path))


def test_the_command_line_refuses_a_misspelt_plugin_source_key_with_exit_2(tmp_path):
    out = _tbexp(_site(tmp_path), tmp_path, "source=damped", "source.decay_rat=0.2", f"runs_dir={tmp_path / 'runs'}")
    assert out.returncode == 2, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.endswith("…")]
    assert lines == ["tbexp: error: source.decay_rat: unknown config key (did you mean source.decay_rate?)"]
    assert not (tmp_path / "runs" / "cache").exists()


def test_the_command_line_refuses_a_wrong_type_for_a_plugin_source_key_with_exit_2(tmp_path):
    out = _tbexp(_site(tmp_path), tmp_path, "source=damped", "source.decay_rate=abc", f"runs_dir={tmp_path / 'runs'}")
    assert out.returncode == 2, out.stderr
    lines = [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.endswith("…")]
    assert lines == ["tbexp: error: source.decay_rate: Value 'abc' of type 'str' could not be converted to Float"]


def test_the_source_plugin_guide_example_runs_as_written(monkeypatch):
    import re
    import types

    from tbexp.sources.base import TestSpec
    from tbexp.sources.registry import build_params as build

    text = (TESTS.parent / "docs" / "plugins.md").read_text()
    (block,) = re.findall(r"```py\n(# src/tbexp_damped/__init__.py.*?)```", text, re.S)
    module = types.ModuleType("tbexp_damped")
    monkeypatch.setitem(sys.modules, "tbexp_damped", module)
    exec(compile(block, "docs/plugins.md", "exec"), module.__dict__)
    cfg = {"name": "damped", **__import__("dataclasses").asdict(build(module.DampedParams, {"decay_rate": 0.1}))}
    src = module.DampedSource(source_cfg=cfg, case_cfg={"name": "c", "angles_deg": [6.0]}, repeats=2, seed=0)
    assert len(src.tests()) == 2
    rec = src.load(TestSpec(case="c", theta0_deg=6.0, repeat=0))
    i = int(round(10.0 * 100.0))  # t = 10 s: the amplitude has fallen by exp(-0.1 × 10)
    assert rec.t[i] == pytest.approx(10.0)
    assert rec.theta[i] == pytest.approx(math.radians(6.0) * math.exp(-1.0) * math.cos(40.0), rel=1e-12)
    with pytest.raises(ConfigError, match=r"^source\.shape: shape must be 'cos' or 'sin', got 'square'$"):
        build(module.DampedParams, {"shape": "square"})
