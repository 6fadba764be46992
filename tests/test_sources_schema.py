"""Each built-in source has its own schema node, generated from its params dataclass: a misspelt
key, a wrong type or a bad choice is one line naming ``source.<key>``, before any test runs."""

from __future__ import annotations

import ast
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from helpers import SMALL, compose_cfg, run_tbexp

import tbexp
from tbexp.errors import ConfigError
from tbexp.experiment.run.runner import run_study
from tbexp.experiment.run.study import prepare
from tbexp.sources import write_csv_record
from tbexp.sources.registry import build_params, discover, registry

PKG = Path(__file__).resolve().parents[1] / "tbexp"
FAST = SMALL + ["tracking.enabled=false", "figures.enabled=false", "case=case2", "case.angles_deg=[8.6]"]


MEASURED = [o for o in FAST if not o.startswith("source.")]


def _tbexp(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return run_tbexp(*args, f"runs_dir={cwd / 'runs'}", cwd=cwd)


def _errors(out: subprocess.CompletedProcess) -> list[str]:
    return [ln for ln in out.stderr.splitlines() if ln.strip() and not ln.endswith("…")]


# --- the command line ------------------------------------------------------------------------
def test_a_misspelt_source_key_is_refused_with_exit_2_naming_the_key(tmp_path):
    out = _tbexp(tmp_path, "source.duraton=30")
    assert out.returncode == 2, out.stderr
    assert _errors(out) == ["tbexp: error: source.duraton: unknown config key (did you mean source.duration?)"]
    assert not (tmp_path / "runs" / "cache").exists()  # nothing ran


def test_a_key_of_another_source_is_refused_with_the_valid_keys(tmp_path):
    out = _tbexp(tmp_path, "source=csv", f"source.root={tmp_path}", "source.solver=exact")
    assert out.returncode == 2, out.stderr
    assert _errors(out) == ["tbexp: error: source.solver: unknown config key; valid keys here: name, root, sanity, "
                            "frequency_tolerance, unsettled, cutoff, order, calibration"]


# --- prepare: the config mapping against the params dataclass --------------------------------
def test_a_misspelt_key_added_with_plus_is_refused_before_any_test(tmp_path):
    with pytest.raises(ConfigError, match=r"^source\.noise\.angel_deg: unknown key \(did you mean 'angle_deg'\?\)$"):
        prepare(compose_cfg(FAST + ["+source.noise.angel_deg=0.1"], runs_dir=tmp_path))


def test_a_bad_choice_names_the_key_and_the_nearest_choice(tmp_path):
    with pytest.raises(ConfigError, match=r"^source\.solver: solver must be one of auto \| exact \| fast \| dop853 \| "
                                          r"general, got 'exakt' \(did you mean 'exact'\?\)$"):
        prepare(compose_cfg(FAST + ["source.solver=exakt"], runs_dir=tmp_path))


@pytest.mark.parametrize("solver", ["fast", "dop853", "general", "exact"])
def test_every_solver_of_simulate_is_accepted(solver, tmp_path):
    assert prepare(compose_cfg(FAST + [f"source.solver={solver}"], runs_dir=tmp_path)).source.solver == solver


def test_a_misspelt_render_keyword_names_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"^source\.options\.render\.resolutin: unknown key "
                                          r"\(did you mean 'resolution'\?\)$"):
        prepare(compose_cfg(FAST + ["+source.options.render.resolutin=[640,360]"], runs_dir=tmp_path))


def test_a_misspelt_calibration_key_names_the_key(tmp_path):
    (tmp_path / "case2").mkdir()
    with pytest.raises(ConfigError, match=r"^source\.calibration\.scale_px_per: unknown key "
                                          r"\(did you mean 'scale_px_per_m'\?\)$"):
        prepare(compose_cfg(MEASURED + ["source=video", f"source.root={tmp_path}",
                                    "+source.calibration.scale_px_per=3900"], runs_dir=tmp_path / "runs"))


def test_a_plain_dict_is_checked_like_a_composed_config():
    with pytest.raises(ConfigError, match=r"^source\.rate: Value 'fast' of type 'str' could not be converted to Float$"):
        build_params("simulated", {"rate": "fast"})
    assert build_params("simulated", {"rate": "120"}).rate == 120.0  # converted as Hydra converts


def test_a_required_key_left_out_is_named():
    with pytest.raises(ConfigError, match=r"^source\.root: missing value \(required for source=csv\)$"):
        build_params("csv", {"name": "csv"})


def test_a_csv_calibration_override_reaches_the_reader(tmp_path):
    root = tmp_path / "study"
    d = root / "case2" / "8.6deg"
    d.mkdir(parents=True)
    rec = tbexp.simulate("case2", 8.6, duration=40.0, settle=5.0)
    write_csv_record(rec.replace(theta=np.degrees(rec.theta)), d / "rep01.csv")  # an export in degrees
    cfg = compose_cfg(MEASURED + ["source=csv", f"source.root={root}", "+source.calibration.angle_unit=deg"],
                      runs_dir=tmp_path / "runs")
    (r,) = run_study(cfg).results
    assert r.ok, r.errors
    assert r.info["theta0_actual_deg"] == pytest.approx(math.degrees(rec.theta[0]), rel=1e-9)


# --- the registry ------------------------------------------------------------------------
def test_the_builtin_sources_are_registered_with_their_params():
    from tbexp.sources.params import CsvParams, SimulatedParams, VideoParams

    assert {n: e.params for n, e in registry().entries.items()} == {
        "simulated": SimulatedParams, "csv": CsvParams, "video": VideoParams}


def test_a_broken_source_plugin_is_skipped_with_a_warning_and_named_when_asked_for():
    class EP:
        name, value, dist = "broken", "nowhere:Source", None

        def load(self):
            raise ImportError("No module named 'nowhere'")

    with pytest.warns(RuntimeWarning, match=r"skipping source plugin 'broken' \(nowhere:Source\)"):
        reg = discover([EP()])
    with pytest.raises(ConfigError, match=r"source\.name = 'broken': the source plugin failed to import: ImportError"):
        reg.get("broken")


def test_an_unknown_source_name_gets_a_did_you_mean():
    with pytest.raises(ConfigError, match=r"source\.name = 'simulatd': unknown source \(did you mean 'simulated'\?\)"):
        registry().get("simulatd")


def _source_lookups(path: Path) -> list[str]:
    """Calls that build a built-in source class or read the ``tbexp.sources`` entry points."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call):
            continue
        fn = node.func
        name = fn.id if isinstance(fn, ast.Name) else (fn.attr if isinstance(fn, ast.Attribute) else "")
        if name in ("SimulatedSource", "VideoSource", "CsvSource"):
            out.append(f"{node.lineno} builds {name}")
        group = [ast.unparse(k.value) for k in node.keywords if k.arg == "group"]
        if name == "entry_points" and group and (group[0] == "SOURCE_GROUP" or "tbexp.sources" in group[0]):
            out.append(f"{node.lineno} reads the source entry points")
    return out


def test_sources_are_looked_up_only_through_the_registry():
    offenders = [f"{p.relative_to(PKG.parent)}:{hit}" for p in sorted(PKG.rglob("*.py"))
                 if p.name != "registry.py" or p.parent.name != "sources" for hit in _source_lookups(p)]
    assert offenders == []


def test_the_lookup_check_finds_a_direct_construction(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from tbexp.sources.simulated import SimulatedSource\nSimulatedSource(source_cfg={})\n"
                 "entry_points(group='tbexp.sources')\n")
    assert _source_lookups(f) == ["2 builds SimulatedSource", "3 reads the source entry points"]


@pytest.mark.parametrize("name", ["tbexp.sources.registry", "tbexp.sources.params"])
def test_examples_of_the_source_schema_modules_run(name):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_a_source_whose_params_the_config_cannot_hold_is_skipped_with_a_warning():
    import dataclasses as dc

    @dc.dataclass(frozen=True)
    class Odd:
        window: object = dc.field(default_factory=object)  # no config type

    class OddSource:
        name, params = "odd", Odd

    class EP:
        name, value, dist = "odd", "somewhere:OddSource", None

        def load(self):
            return OddSource

    with pytest.warns(RuntimeWarning, match=r"skipping source plugin 'odd'"):
        reg = discover([EP()])
    assert "odd" not in reg.entries and "odd" in reg.failed


def test_two_sources_with_one_name_warn_the_builtin_keeps_it_and_the_other_is_reached_by_its_distribution():
    from importlib.metadata import entry_points

    from tbexp.sources.params import SimulatedParams

    class OtherSimulated:  # a plugin's source that took a built-in's name
        name, params = "simulated", None

    class EP:
        name, value = "simulated", "tbexp_other:OtherSimulated"
        dist = type("Dist", (), {"name": "tbexp-other", "version": "1.0"})()

        def load(self):
            return OtherSimulated

    with pytest.warns(RuntimeWarning, match=r"2 sources are named 'simulated': .*'simulated' is tbexp:simulated, "
                                            r"use 'tbexp-other:simulated' for the other"):
        reg = discover([EP(), *entry_points(group="tbexp.sources")])  # the plugin first: the order does not matter
    assert reg.get("simulated").params is SimulatedParams and reg.entries["simulated"].builtin
    assert reg.get("tbexp-other:simulated").cls is OtherSimulated
    with pytest.raises(ConfigError, match=r"source\.name = 'tbexp-other:simulatd': unknown source"):
        reg.get("tbexp-other:simulatd")
