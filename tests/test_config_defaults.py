"""One place per default (issue #29): each is written once, and every other layer reads it there.

The top-level keys, tracking and figures: the structured schema
(``tbexp/experiment/config/schema.py``), which ``conf/`` does not repeat. The barrier: the
model (:func:`tbexp.model.pendulum.barrier_defaults`, from :mod:`tbexp.model.apparatus`), which
the schema and ``conf/case/_base.yaml`` read. The tests below check that a default is written
once, and that each reader gets it from there; the sources' nodes and the analyzers' parameters
(other parts) are still compared with their YAML.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
from pathlib import Path

import pytest
import yaml
from helpers import compose_cfg
from omegaconf import OmegaConf

from tbexp.experiment.config import schema
from tbexp.model.apparatus import (
    BALL_DIAMETER,
    BARRIER_SIDE,
    CLEARANCE,
    FRAME_RATE,
    FRICTION,
    LENGTH,
    MAGNET_ARM,
    OMEGA0,
    RESTITUTION,
    VISCOUS,
    model_defaults,
)
from tbexp.model.cases import base_case, case_names, conf_dir, load_case
from tbexp.model.pendulum import Barrier, PendulumModel, barrier_defaults
from tbexp.signal import PAPER_NORMALIZATION

PKG = Path(__file__).resolve().parents[1] / "tbexp"


def _yaml(*parts: str):
    with open(conf_dir().joinpath(*parts)) as fh:
        return yaml.safe_load(fh)


def _field_default(cls, name: str):
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory()  # type: ignore[misc]


# --- the case files: base + deltas -----------------------------------------------------


@pytest.mark.parametrize("case", case_names())
def test_load_case_equals_the_hydra_composition(case, tmp_path):
    composed = OmegaConf.to_container(compose_cfg([f"case={case}"], runs_dir=tmp_path).case, resolve=True)
    mine = OmegaConf.to_container(OmegaConf.merge(OmegaConf.structured(schema.CaseConfig), load_case(case)),
                                  resolve=True)
    assert mine == composed


@pytest.mark.parametrize("case", case_names())
def test_each_case_states_only_its_deltas_over_the_base(case):
    own = _yaml("case", f"{case}.yaml")
    assert own.get("defaults") == ["_base", "_self_"]
    base = base_case()
    for key in ("stiffness", "omega0", "viscous", "friction", "length"):
        assert key not in own, f"{case}.yaml repeats {key} of _base.yaml"
    for key, value in (own.get("barrier") or {}).items():
        assert base["barrier"].get(key) != value, f"{case}.yaml repeats barrier.{key} of _base.yaml"


def test_the_base_states_no_barrier_default():
    assert "barrier" not in _yaml("case", "_base.yaml")


def test_the_base_states_no_identified_model_default():
    assert not set(_yaml("case", "_base.yaml")) & set(model_defaults())


def test_the_identified_model_is_the_apparatus_in_the_model_the_schema_and_every_case(tmp_path):
    want = {"stiffness": "linear", "omega0": OMEGA0, "viscous": VISCOUS, "friction": FRICTION, "length": LENGTH}
    assert model_defaults() == want
    sig = inspect.signature(PendulumModel.from_params).parameters
    assert {k: sig[k].default for k in want} == want
    assert {k: _field_default(schema.CaseConfig, k) for k in want} == want
    assert {k: base_case()[k] for k in want} == want
    composed = compose_cfg(["case=case2"], runs_dir=tmp_path).case
    assert {k: composed[k] for k in want} == want


def test_a_case_without_barrier_values_gets_the_models():
    assert base_case()["barrier"] == barrier_defaults()
    assert load_case("case2")["barrier"] == {**barrier_defaults(), "enabled": True}


def test_the_model_barrier_is_the_apparatus():
    assert (Barrier.restitution, Barrier.side) == (RESTITUTION, BARRIER_SIDE)
    assert barrier_defaults()["clearance"] == CLEARANCE
    sig = inspect.signature(PendulumModel.from_params).parameters
    assert (sig["restitution"].default, sig["barrier_side"].default, sig["chatter_velocity"].default) == (
        Barrier.restitution, Barrier.side, Barrier.chatter_velocity)


def test_schema_barrier_defaults_are_the_models():
    assert {f.name: _field_default(schema.BarrierConfig, f.name) for f in dataclasses.fields(schema.BarrierConfig)} \
        == barrier_defaults()


def test_the_composed_barrier_is_the_models(tmp_path):
    composed = OmegaConf.to_container(compose_cfg(["case=case1"], runs_dir=tmp_path).case.barrier)
    assert composed == barrier_defaults()


def test_a_case_missing_its_grid_names_the_key(tmp_path, monkeypatch):
    from tbexp.errors import ConfigError
    from tbexp.model import cases

    conf = tmp_path / "conf"
    (conf / "case").mkdir(parents=True)
    (conf / "case" / "_base.yaml").write_text((conf_dir() / "case" / "_base.yaml").read_text())
    (conf / "case" / "mine.yaml").write_text("defaults:\n  - _base\n  - _self_\nname: mine\n")
    monkeypatch.setenv("TBEXP_CONF", str(conf))
    cases._read_case.cache_clear()
    try:
        with pytest.raises(ConfigError, match="case.angles_deg"):
            load_case("mine")
    finally:
        cases._read_case.cache_clear()


# --- the sources: one node each, generated from its params dataclass ---------------------

SOURCES = ("simulated", "csv", "video")


def _source_yaml(name: str) -> dict:
    own = _yaml("source", f"{name}.yaml")
    assert own.pop("defaults") == [{"/schema/source@_here_": name}, "_self_"], f"conf/source/{name}.yaml must extend its schema"
    return own


def _node_defaults(name: str) -> dict:
    from tbexp.sources.registry import config_node

    return OmegaConf.to_container(OmegaConf.structured(config_node(name)))


@pytest.mark.parametrize("name", SOURCES)
def test_source_yaml_states_no_default(name):
    assert _source_yaml(name) == {}  # the params dataclass states each one (the schema node is made from it)


@pytest.mark.parametrize("name", SOURCES)
def test_source_schema_node_is_the_params_dataclass(name):
    from tbexp.sources.registry import get_source

    params = get_source(name).params
    node = _node_defaults(name)
    assert node.pop("name") == name
    assert list(node) == [f.name for f in dataclasses.fields(params)]
    for f in dataclasses.fields(params):
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            assert node[f.name] == "???", f.name  # required: the YAML says ??? too
        else:
            value = _field_default(params, f.name)
            assert node[f.name] == (dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value), f.name


@pytest.mark.parametrize("name", SOURCES)
def test_composed_source_is_the_params_dataclass(name, tmp_path):
    ov = [f"source={name}"] + ([f"source.root={tmp_path}"] if name != "simulated" else [])
    composed = OmegaConf.to_container(compose_cfg(ov, runs_dir=tmp_path).source)
    want = _node_defaults(name)
    if name != "simulated":
        want["root"] = str(tmp_path)
    assert composed == want


def test_simulated_defaults_in_code_are_the_params():
    from tbexp.sources.params import SimulatedParams
    from tbexp.sources.simulated import shipped_defaults

    assert shipped_defaults() == {"name": "simulated", **dataclasses.asdict(SimulatedParams())}


def test_simulated_rate_is_the_camera_rate():
    assert _node_defaults("simulated")["rate"] == FRAME_RATE


def test_the_schema_has_no_catch_all_source_node():
    import typing

    assert typing.get_type_hints(schema.TbexpConfig)["source"] is typing.Any  # each source brings its own
    assert not hasattr(schema, "SourceConfig")


# --- tracking ---------------------------------------------------------------------------


def test_the_tracking_yaml_states_no_default():
    assert not _yaml("tracking", "mlflow.yaml")


def test_composed_tracking_is_the_schema(tmp_path):
    composed = OmegaConf.to_container(compose_cfg(["study=paper"], runs_dir=tmp_path).tracking, resolve=True)
    want = schema.defaults(schema.TrackingConfig)
    want["experiment"] = "tbexp-paper"
    assert composed == want


TOP_LEVEL = ("repeats", "seed", "study", "runs_dir", "workers", "force", "timeout", "retry_failed", "lock_wait",
             "progress")


def test_config_yaml_states_no_top_level_default():
    assert not set(TOP_LEVEL) & set(_yaml("config.yaml"))


@pytest.mark.parametrize("key", TOP_LEVEL)
def test_composed_top_level_keys_are_the_schema(key, tmp_path):
    composed = compose_cfg([], runs_dir=tmp_path if key != "runs_dir" else None)
    assert composed[key] == _field_default(schema.TbexpConfig, key)


def test_prepare_completes_a_config_from_the_schema(tmp_path):
    from tbexp.experiment.run.study import prepare, to_container

    c = to_container(compose_cfg(["case.angles_deg=[3.0]"], runs_dir=tmp_path))
    for key in ("repeats", "seed", "timeout", "figures"):
        c.pop(key)
    c["case"]["barrier"].pop("restitution")
    got = prepare(c, preflight=False).cfg
    assert (got["repeats"], got["seed"], got["timeout"]) == (8, 0, 300.0)
    assert got["figures"] == schema.defaults(schema.FiguresConfig)
    assert got["case"]["barrier"]["restitution"] == RESTITUTION


def test_the_validation_reads_the_schema_defaults():
    from tbexp.experiment.config.validate import _Checker

    ck = _Checker({"case": {}})
    assert ck.get("repeats") == 8 and ck.get("case.barrier.restitution") == RESTITUTION
    assert ck.get("figures.dpi") == schema.FiguresConfig.dpi and ck.get("case.name") is None


def test_composed_experiment_name_follows_the_study(tmp_path):
    assert compose_cfg(["study=mine"], runs_dir=tmp_path).tracking.experiment == "tbexp-mine"


# --- analyzers: envelope and normalisation ----------------------------------------------


def _envelope_signature():
    from tbexp.signal import envelope

    return {k: p.default for k, p in inspect.signature(envelope).parameters.items()
            if p.default is not inspect.Parameter.empty}


@pytest.mark.parametrize("yaml_file", ["default.yaml", "full.yaml"])
def test_envelope_defaults_agree_in_signal_analyzer_and_yaml(yaml_file):
    from tbexp.analyzers.builtin import EnvelopeParams

    sig = _envelope_signature()
    params = dataclasses.asdict(EnvelopeParams())
    analyzer_only = {"extrapolated_warning"}  # the analyzer's warning, not an envelope parameter
    assert set(params) - analyzer_only <= set(sig)
    for key, value in params.items():
        if key not in analyzer_only:
            assert sig[key] == value, f"EnvelopeParams.{key} = {value!r}, tbexp.signal.envelope: {sig[key]!r}"
    shipped = (_yaml("analyzers", yaml_file).get("params") or {}).get("envelope") or {}
    for key, value in shipped.items():
        assert params[key] == value, f"conf/analyzers/{yaml_file} envelope.{key} = {value!r}, analyzer: {params[key]!r}"


@pytest.mark.parametrize("yaml_file", ["default.yaml", "full.yaml"])
def test_normalisation_agrees_in_signal_analyzer_and_yaml(yaml_file):
    from tbexp.analyzers.builtin import ProductParams

    assert ProductParams().normalization == PAPER_NORMALIZATION
    shipped = ((_yaml("analyzers", yaml_file).get("params") or {}).get("tb_product") or {})
    assert shipped.get("normalization", PAPER_NORMALIZATION) == PAPER_NORMALIZATION
    assert inspect.signature(__import__("tbexp.signal", fromlist=["tb_product"]).tb_product
                             ).parameters["normalization"].default == PAPER_NORMALIZATION


# --- the apparatus constants: written once ---------------------------------------------


def _literals(value: float) -> list[str]:
    """``file:line`` of every float literal ``value`` in tbexp/ (docstrings and comments aside)."""
    hits = []
    for path in sorted(PKG.rglob("*.py")):
        if "conf" in path.relative_to(PKG).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and type(node.value) is float and node.value == value:
                hits.append(f"{path.relative_to(PKG.parent)}:{node.lineno}")
    return hits


def test_length_literal_is_written_once_in_the_files_of_this_part():
    mine = ("tbexp/model/apparatus.py", "tbexp/model/cases.py", "tbexp/identify/", "tbexp/paper/", "tbexp/record.py")
    hits = [h for h in _literals(LENGTH) if h.startswith(mine)]
    assert [h.split(":")[0] for h in hits] == ["tbexp/model/apparatus.py"]


def test_length_literal_is_written_once():
    assert [h.split(":")[0] for h in _literals(LENGTH)] == ["tbexp/model/apparatus.py"]


def test_ball_diameter_literal_is_written_once():
    assert [h.split(":")[0] for h in _literals(BALL_DIAMETER)] == ["tbexp/model/apparatus.py"]


def test_magnet_arm_literal_is_written_once():
    assert [h.split(":")[0] for h in _literals(MAGNET_ARM)] == ["tbexp/model/apparatus.py"]


@pytest.mark.parametrize("case", ["case3", "case3_hill_in_front"])
def test_dipole_arm_of_the_shipped_cases_is_the_apparatus(case):
    assert load_case(case)["magnets"]["arm"] == MAGNET_ARM


def test_normalisation_literal_is_written_once():
    assert [h.split(":")[0] for h in _literals(PAPER_NORMALIZATION)] == ["tbexp/signal/product.py"]


def test_length_defaults_in_signatures_are_the_apparatus():
    from tbexp.identify.response import model_response
    from tbexp.identify.restitution_fit import fit_restitution
    from tbexp.model.pendulum import PendulumModel

    for fn in (model_response, fit_restitution, PendulumModel.from_params):
        assert inspect.signature(fn).parameters["length"].default == LENGTH, fn.__qualname__
    assert _field_default(PendulumModel, "length") == LENGTH


# --- restitution and repeats: one literal each ------------------------------------------

REPO = PKG.parent


def _code_hits(value, word: str) -> list[str]:
    """``file:line`` of every literal ``value`` in tbexp/ on a line that names ``word`` (not in strings)."""
    hits = []
    for path in sorted(PKG.rglob("*.py")):
        if "conf" in path.relative_to(PKG).parts:
            continue
        lines = path.read_text().splitlines()
        for node in ast.walk(ast.parse(path.read_text())):
            if (isinstance(node, ast.Constant) and type(node.value) is type(value) and node.value == value
                    and word in lines[node.lineno - 1].lower()):
                hits.append(f"{path.relative_to(REPO)}:{node.lineno}")
    return hits


def _yaml_hits(pattern: str) -> list[str]:
    rx = re.compile(pattern)
    return [f"{p.relative_to(REPO)}:{i}" for p in sorted((REPO / "conf").rglob("*.yaml"))
            for i, line in enumerate(p.read_text().splitlines(), 1) if rx.search(line.split("#")[0])]


def test_restitution_is_written_once():
    assert [h.split(":")[0] for h in _code_hits(RESTITUTION, "restitution")] == ["tbexp/model/apparatus.py"]
    assert _yaml_hits(r"^\s*restitution:\s*0\.6\s*$") == []


def test_repeats_is_written_once():
    assert [h.split(":")[0] for h in _code_hits(8, "repeats")] == ["tbexp/experiment/config/schema.py"]
    assert _yaml_hits(r"^repeats:\s*8\s*$") == []  # an experiment may set its own


def test_the_timeout_default_is_the_schemas():
    from tbexp.experiment.run.study import DEFAULT_TIMEOUT

    assert DEFAULT_TIMEOUT == schema.TbexpConfig.timeout
    assert [h.split(":")[0] for h in _code_hits(300.0, "timeout") if "figure_process" not in h] == [
        "tbexp/experiment/config/schema.py"]
