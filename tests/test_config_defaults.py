"""One place per default: the case files, the schema, the shipped YAML and the code agree.

Where a value is written in several places (the structured schema in
``tbexp/experiment/schema.py``, the shipped YAML in ``conf/``, a signature default in the
code), the tests below compare them. A disagreement that lives in a file of another part of
the project is marked ``xfail(strict=True)`` with the file and line in the reason: when it
is fixed the test passes, strict xfail reports it, and the marker goes.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
from pathlib import Path

import pytest
import yaml
from helpers import compose_cfg
from omegaconf import OmegaConf

from tbexp.experiment.config import schema
from tbexp.model.apparatus import BALL_DIAMETER, BARRIER_SIDE, CLEARANCE, FRAME_RATE, LENGTH, MAGNET_ARM, RESTITUTION
from tbexp.model.cases import base_case, case_names, conf_dir, load_case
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


def test_base_case_is_the_apparatus():
    base = base_case()
    assert base["length"] == LENGTH
    assert base["barrier"]["clearance"] == CLEARANCE
    assert base["barrier"]["restitution"] == RESTITUTION
    assert base["barrier"]["side"] == BARRIER_SIDE


def test_schema_barrier_defaults_are_the_base():
    base = base_case()["barrier"]
    for key, value in base.items():
        assert _field_default(schema.BarrierConfig, key) == value, key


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
def test_source_yaml_states_exactly_the_schema_defaults(name):
    assert _source_yaml(name) == _node_defaults(name)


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
def test_composed_source_is_the_yaml(name, tmp_path):
    ov = [f"source={name}"] + ([f"source.root={tmp_path}"] if name != "simulated" else [])
    composed = OmegaConf.to_container(compose_cfg(ov, runs_dir=tmp_path).source)
    want = _source_yaml(name)
    if name != "simulated":
        want["root"] = str(tmp_path)
    assert composed == want


def test_simulated_defaults_in_code_are_the_params():
    from tbexp.sources.params import SimulatedParams
    from tbexp.sources.simulated import shipped_defaults

    assert shipped_defaults() == {"name": "simulated", **dataclasses.asdict(SimulatedParams())}


def test_simulated_rate_is_the_camera_rate():
    assert _source_yaml("simulated")["rate"] == FRAME_RATE


def test_the_schema_has_no_catch_all_source_node():
    import typing

    assert typing.get_type_hints(schema.TbexpConfig)["source"] is typing.Any  # each source brings its own
    assert not hasattr(schema, "SourceConfig")


# --- tracking ---------------------------------------------------------------------------


def test_tracking_experiment_schema_matches_yaml():
    assert _field_default(schema.TrackingConfig, "experiment") == _yaml("tracking", "mlflow.yaml")["experiment"]


@pytest.mark.parametrize("key", ["enabled", "uri", "log_tests", "batch_size"])
def test_tracking_schema_matches_yaml(key):
    assert _field_default(schema.TrackingConfig, key) == _yaml("tracking", "mlflow.yaml")[key]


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
