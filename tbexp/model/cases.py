"""The shipped cases (``conf/case/*.yaml``) as plain mappings and models.

The configs ship inside the package (``tbexp/conf``, read with :mod:`importlib.resources`),
so an installed wheel finds them without a checkout. A case file names its base in a
Hydra defaults list (``defaults: [_base, _self_]``) and states only what differs;
:func:`load_case` composes it the way Hydra does (OmegaConf merge of the defaults in
order, ``_self_`` where it stands), so ``tbexp.simulate("case2", …)`` and
``tbexp case=case2`` read the same values.
"""

from __future__ import annotations

import os
from functools import cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

if TYPE_CHECKING:
    from omegaconf import DictConfig

    from .pendulum import PendulumModel

__all__ = ["conf_dir", "load_case", "base_case", "case_model", "case_names", "CASE_NAMES"]

CASE_NAMES = ("case1", "case2", "case3")


def conf_dir() -> Path:
    """The Hydra config folder: ``$TBEXP_CONF``, else the configs shipped in the package.

    Returns
    -------
    pathlib.Path
        A directory holding ``config.yaml`` and the config groups (``case/``, ``source/``…).

    Raises
    ------
    FileNotFoundError
        When neither exists (e.g. a zipped install).
    """
    env = os.environ.get("TBEXP_CONF")
    if env:
        return Path(env).resolve()
    shipped = resources.files("tbexp") / "conf"
    if isinstance(shipped, Path) and (shipped / "config.yaml").is_file():
        return shipped.resolve()
    raise FileNotFoundError(
        "tbexp: config folder not found in the installed package; set TBEXP_CONF to a conf/ directory"
    )


def case_names() -> list[str]:
    """The case configs in ``conf/case`` (without the ``_``-prefixed bases), sorted."""
    return sorted(p.stem for p in (conf_dir() / "case").glob("*.yaml") if not p.stem.startswith("_"))


def _read_yaml(path: Path) -> dict:
    import yaml

    from ..errors import ConfigError

    with open(path) as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of case parameters")
    return data


def _compose(name: str, chain: tuple[str, ...] = ()) -> DictConfig:
    """The case ``name`` merged over its defaults list (an OmegaConf ``DictConfig``)."""
    from omegaconf import OmegaConf

    from ..errors import ConfigError

    folder = conf_dir() / "case"
    path = folder / f"{name}.yaml"
    if name in chain:
        raise ConfigError(f"{path}: defaults list loops back to {name!r} ({' -> '.join(chain + (name,))})")
    if not path.is_file():
        import difflib

        known = case_names()
        close = difflib.get_close_matches(name, known, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ConfigError(f"unknown case {name!r}{hint}: no file {path} (known: {known})")
    data = _read_yaml(path)
    defaults = data.pop("defaults", None) or []
    if not isinstance(defaults, list):
        raise ConfigError(f"{path}: defaults must be a list, got {type(defaults).__name__}")
    parts = []
    for entry in defaults:
        if entry == "_self_":
            parts.append(OmegaConf.create(data))
        elif isinstance(entry, str):
            parts.append(_compose(entry, chain + (name,)))
        else:
            raise ConfigError(f"{path}: defaults entry {entry!r}: only names of case files and _self_ are supported")
    if "_self_" not in defaults:  # Hydra appends _self_ when it is not listed
        parts.append(OmegaConf.create(data))
    return cast("DictConfig", OmegaConf.merge(*parts))  # mappings merged: a DictConfig


def _with_model_defaults(cfg: Any) -> Any:
    """The composed case over the model's defaults: its identified model and its barrier block (the base states none)."""
    from omegaconf import OmegaConf

    from .apparatus import model_defaults
    from .pendulum import barrier_defaults

    cfg = OmegaConf.merge(model_defaults(), cfg)
    cfg.barrier = OmegaConf.merge(barrier_defaults(), cfg.get("barrier") or {})
    return cfg


@cache
def _read_case(name: str) -> dict:
    from omegaconf import OmegaConf
    from omegaconf.errors import MissingMandatoryValue

    from ..errors import ConfigError

    try:
        return OmegaConf.to_container(_with_model_defaults(_compose(name)), resolve=True, throw_on_missing=True)  # type: ignore[return-value]
    except MissingMandatoryValue as err:
        raise ConfigError(f"case {name!r}: missing value for case.{err.full_key}") from err


def load_case(name: str) -> dict[str, Any]:
    """The case config by name (base plus the case's deltas), as a fresh nested dict.

    Parameters
    ----------
    name : str
        A file stem in ``conf/case`` (``"case1"``, ``"case2"``, ``"case3"``, …).

    Returns
    -------
    dict
        The composed mapping, the same values as ``tbexp case=<name>`` composes.

    Raises
    ------
    tbexp.errors.ConfigError
        Unknown case, a file that is not a mapping, or a missing value (names the key).

    Examples
    --------
    >>> from tbexp.model.cases import load_case
    >>> c = load_case("case2")
    >>> c["barrier"]["enabled"], c["length"]
    (True, 1.168)
    """
    import copy

    return copy.deepcopy(_read_case(name))


def base_case() -> dict[str, Any]:
    """The values every case shares (``conf/case/_base.yaml``), without the per-case ``name`` and grid.

    Examples
    --------
    >>> from tbexp.model.cases import base_case
    >>> b = base_case()
    >>> b["omega0"], b["barrier"]["restitution"], "angles_deg" in b
    (2.8247, 0.6, False)
    """
    import copy

    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(_with_model_defaults(_compose("_base")), resolve=True, throw_on_missing=False)
    assert isinstance(cfg, dict)
    return copy.deepcopy({str(k): v for k, v in cfg.items() if v != "???"})


def case_model(case: Any) -> PendulumModel:
    """A :class:`~tbexp.model.pendulum.PendulumModel` from a case name, mapping or model.

    Parameters
    ----------
    case : str, mapping or PendulumModel
        A shipped case's name (``"case1"`` … ``"case3"``, see :func:`load_case`), a case
        config (a dict or an OmegaConf node with the keys of ``conf/case/*.yaml``), or a
        model (returned as it is).

    Returns
    -------
    PendulumModel

    Raises
    ------
    TypeError
        Anything else.

    Examples
    --------
    >>> from tbexp.model import case_model
    >>> m = case_model("case2")
    >>> m.name, m.barrier is not None, m.is_linear
    ('case2', True, True)
    """
    from .pendulum import PendulumModel

    if isinstance(case, PendulumModel):
        return case
    if isinstance(case, str):
        case = load_case(case)
    if hasattr(case, "items"):
        from omegaconf import OmegaConf

        if OmegaConf.is_config(case):
            case = OmegaConf.to_container(case, resolve=True)
        return PendulumModel.from_config(case)
    raise TypeError(f"case must be a name, a mapping or a PendulumModel, got {type(case).__name__}")
