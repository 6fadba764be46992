"""Structured-config schemas: every YAML in ``conf/`` is validated against these.

Hydra merges the config files into these dataclasses (the primary config extends
``tbexp_schema``), so a misspelt key, a wrong type or a missing value is reported
with its full key path (``case.barrier.restitutio``) before any test runs.

Each default is stated here once (the barrier's come from the model,
:func:`tbexp.model.pendulum.barrier_defaults`): ``conf/`` does not repeat them, and the run
code reads them through :func:`with_defaults`. The range or choices of a field are stated
with it (:func:`checked`), and the one validation pass (:mod:`.validate`) reads them here.

The ``source`` node has no class here: each installed source (built-in or plugin) has its
own node, generated from the source's params dataclass and stored as
``schema/source/<name>`` (:func:`tbexp.sources.registry.register_source_schemas`).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from ...model.apparatus import model_defaults
from ...model.pendulum import barrier_defaults
from ...tracking.artifacts import FIGURE_DPI

__all__ = [
    "BarrierConfig",
    "MagnetsConfig",
    "CaseConfig",
    "AnalyzersConfig",
    "TrackingConfig",
    "FiguresConfig",
    "TbexpConfig",
    "register_schemas",
    "defaults",
    "default_of",
    "with_defaults",
    "checked",
]


def checked(default: Any = MISSING, **rule: Any) -> Any:
    """A schema field with the rule the validation checks it by (:mod:`.validate`, one pass).

    ``rule`` is ``number={lo, hi, lo_open, hi_open, unit, integer, nullable}``, ``choice=(…)``
    or ``name=True`` (a name that becomes part of a path).
    """
    return field(default=default, metadata={"check": rule})


_MODEL = model_defaults()  # the identified model, stated by the model (tbexp.model.apparatus)
_BARRIER = barrier_defaults()  # the model states them (tbexp.model.pendulum.Barrier, tbexp.model.apparatus)


@dataclass
class BarrierConfig:
    enabled: bool = _BARRIER["enabled"]
    clearance: float = checked(_BARRIER["clearance"], number={"lo": 0, "lo_open": True, "unit": "m"})  # delta
    restitution: float = checked(_BARRIER["restitution"], number={"lo": 0, "hi": 1})  # r (eq. 6)
    side: int = checked(_BARRIER["side"], choice=(-1, 1))  # the block's side; release is on the other side
    chatter_velocity: float = checked(_BARRIER["chatter_velocity"], number={"lo": 0, "unit": "rad/s"})


@dataclass
class MagnetsConfig:
    """Magnet model and its parameters (fields of the other models stay null)."""

    model: str = "none"  # none | dipole | inverse_cube | gaussian | magpylib
    # dipole (docs/physics.md §5)
    strength: float | None = None
    offset: float | None = None
    lateral: float | None = None
    vertical: float | None = None
    arm: float | None = None
    stacks: int | None = None
    ball_moment: str | None = None
    # inverse_cube: strength / ((x - position)^2 + height^2)^(3/2)
    position: float | None = None
    height: float | None = None
    length: float | None = None
    # gaussian: height * exp(-(theta - centre)^2 / (2 width^2))
    centre: float | None = None
    width: float | None = None
    # magpylib (finite magnets; also offset, lateral, vertical, arm, stacks, ball_moment)
    shape: str | None = None
    stack_diameter: float | None = None
    stack_height: float | None = None
    stack_count: int | None = None
    stack_polarization: float | None = None
    ball_diameter: float | None = None
    ball_height: float | None = None
    ball_polarization: float | None = None
    inertia: float | None = None
    span: float | None = None
    table_points: int | None = None
    meshing: int | None = None


@dataclass
class CaseConfig:
    name: str = checked(name=True)
    description: str = ""
    stiffness: str = checked(_MODEL["stiffness"], choice=("linear", "sin"))
    omega0: float = checked(_MODEL["omega0"], number={"lo": 0, "lo_open": True, "hi": 1e4, "unit": "rad/s"})
    viscous: float = checked(_MODEL["viscous"], number={"lo": 0, "unit": "1/s"})  # lambda
    friction: float = checked(_MODEL["friction"], number={"lo": 0, "unit": "rad/s^2"})  # mu
    length: float = checked(_MODEL["length"], number={"lo": 0, "lo_open": True, "hi": 100, "unit": "m"})
    barrier: BarrierConfig = field(default_factory=BarrierConfig)
    magnets: MagnetsConfig = field(default_factory=MagnetsConfig)
    angles_deg: list[float] = MISSING


@dataclass
class AnalyzersConfig:
    run: list[str] = field(
        default_factory=lambda: ["envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts"]
    )
    disable: list[str] = field(default_factory=list)  # analyzers switched off (bare or dist:name)
    # starts from every installed analyzer's defaults (register_schemas), validated in prepare()
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class TrackingConfig:
    enabled: bool = True
    uri: str | None = None  # default: MLFLOW_TRACKING_URI, else sqlite:///<runs_dir>/mlflow.db
    experiment: str = checked("tbexp-${study}", name=True)  # one experiment per study
    log_tests: bool = True  # a child run per test
    batch_size: int = checked(900, number={"lo": 1, "hi": 1000, "integer": True})
    system_metrics: bool = False  # MLflow system metrics (CPU, memory) on the case runs; needs psutil


@dataclass
class FiguresConfig:
    enabled: bool = True
    per_angle: bool = False  # Fig. 3 style figures of the first repeat of each angle (figures.per_angle=true)
    curve_points: int = checked(24, number={"lo": 0, "hi": 10000, "integer": True})  # noise-free curve in Fig. 4
    dpi: int = checked(FIGURE_DPI, number={"lo": 10, "hi": 1200, "integer": True})


@dataclass
class TbexpConfig:
    case: CaseConfig = MISSING
    # one node per source, generated from its params dataclass (schema/source/<name>, see
    # tbexp.sources.registry); conf/source/<name>.yaml extends it; `source=<name>` selects it
    source: Any = MISSING
    analyzers: AnalyzersConfig = MISSING
    tracking: TrackingConfig = MISSING
    figures: FiguresConfig = field(default_factory=FiguresConfig)
    repeats: int = checked(8, number={"lo": 1, "hi": 100000, "integer": True})  # tests per angle (the paper: eight)
    seed: int = checked(0, number={"lo": 0, "hi": 2**32 - 1, "integer": True})  # determines a simulated sweep
    study: str = checked("paper", name=True)  # the MLflow experiment is tbexp-<study> unless tracking.experiment is set
    runs_dir: str | None = None  # default: <launch dir>/runs
    workers: int = checked(1, number={"lo": 1, "hi": 512, "integer": True})  # process pool inside one job
    force: bool = False  # recompute cached tests
    # s per test (source + analyzers); a test past it is recorded as failed; null: no limit
    timeout: float | None = checked(300.0, number={"lo": 0, "lo_open": True, "unit": "s", "nullable": True})
    retry_failed: bool = False  # recompute cached failed tests
    # s to wait for a live process holding this job on this store (0: refuse at once)
    lock_wait: float = checked(0.0, number={"lo": 0, "unit": "s"})
    progress: bool = True
    objective: dict[str, Any] = field(default_factory=dict)  # design objective (tbexp.design.objective): the app returns it


def defaults(schema: type = TbexpConfig) -> dict[str, Any]:
    """The schema's defaults as a nested dict (required keys, ``???``, left out).

    Parameters
    ----------
    schema : type
        A schema dataclass (default: the whole config).

    Examples
    --------
    >>> from tbexp.experiment.config.schema import defaults
    >>> d = defaults()
    >>> d["repeats"], d["case"]["barrier"]["restitution"], "name" in d["case"]
    (8, 0.6, False)
    """
    out: dict[str, Any] = {}
    hints = typing.get_type_hints(schema)
    for f in dataclasses.fields(schema):
        value = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            value = defaults(type(value))
        elif value is MISSING or value is dataclasses.MISSING:
            sub = hints.get(f.name)
            if not (isinstance(sub, type) and dataclasses.is_dataclass(sub)):
                continue
            value = defaults(sub)
        out[f.name] = value
    return out


def default_of(path: str) -> Any:
    """The schema's default of one key path (``"case.barrier.restitution"``), ``None`` if it has none.

    Parameters
    ----------
    path : str
        Dot-separated key path from the top of the config.
    """
    node: Any = _DEFAULTS
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def with_defaults(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """A resolved config with every key it leaves out at the schema's default.

    The sections a config group supplies (``case``, ``analyzers``, ``tracking``) are completed
    where present, not added; what Hydra composes already has every key.

    Parameters
    ----------
    cfg : mapping of str to Any
        A resolved, validated config (plain data).
    """
    from omegaconf import OmegaConf

    base = {k: v for k, v in _DEFAULTS.items() if k in cfg or k not in _SECTIONS}
    merged = OmegaConf.merge(OmegaConf.create(base), OmegaConf.create(dict(cfg)))
    out = OmegaConf.to_container(merged, resolve=True)
    assert isinstance(out, dict)
    return {str(k): v for k, v in out.items()}


def register_schemas() -> None:
    """Store the schemas in Hydra's ConfigStore (the primary config extends ``tbexp_schema``)."""
    from hydra.core.config_store import ConfigStore
    from omegaconf import OmegaConf

    from ...analyzers.config import installed_params

    cs = ConfigStore.instance()
    node = OmegaConf.structured(TbexpConfig)
    node.analyzers = AnalyzersConfig(params=installed_params())  # every installed analyzer's defaults
    cs.store(name="tbexp_schema", node=node)
    from ...model.cases import conf_dir
    from ...sources.registry import register_source_schemas

    register_source_schemas(cs, shipped={p.stem for p in (conf_dir() / "source").glob("*.yaml")})


_DEFAULTS = defaults()
#: the top-level sections a config group supplies (required in the schema)
_SECTIONS = {f.name for f in dataclasses.fields(TbexpConfig) if f.default is MISSING}
