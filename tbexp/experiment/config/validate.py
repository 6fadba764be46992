"""Validation of a whole resolved config, before any test and any MLflow call.

:func:`validate_config` checks every key a job reads, by the rules the schema states with each
field (:func:`~tbexp.experiment.config.schema.checked`) and its defaults: the case (its physical parameters and
its angle grid), the source (every numeric parameter finite, in range and in its unit), the
analyzers (installed, "did you mean" for a misspelt name), tracking, figures and every
name that becomes part of a path. Each problem is one line naming the key path, the value
and what is allowed; all problems are reported at once in one :class:`~tbexp.errors.ConfigError`.

Examples
--------
>>> from tbexp.experiment.config.validate import check_name, suggest
>>> check_name("case.name", "case2") is None
True
>>> check_name("case.name", "../../x")
"case.name = '../../x': a name that becomes a path must match [A-Za-z0-9_.-]+ without '..'"
>>> suggest("duratoin", ["duration", "settle", "rate"])
" (did you mean 'duration'?)"
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, get_args, get_type_hints

from ...errors import ConfigError
from .schema import CaseConfig, FiguresConfig, TbexpConfig, TrackingConfig, default_of

#: the top-level sections, each checked by its own step (case, source, analyzers, tracking, figures)
_SECTIONS = ("case", "source", "analyzers", "tracking", "figures")

__all__ = ["validate_config", "check_name", "suggest", "NAME_PATTERN", "unknown_keys", "unknown_key_paths"]

NAME_PATTERN = re.compile(r"[A-Za-z0-9_.-]+")
_NAME_RULE = "a name that becomes a path must match [A-Za-z0-9_.-]+ without '..'"
_ABSENT = object()
_MAX_SAMPLES = 5e7  # samples per record (duration × rate): beyond this a record does not fit in memory


def suggest(key: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or ``''``.

    Parameters
    ----------
    key : str
        The unknown name.
    candidates : iterable of str
        The known names.
    """
    close = difflib.get_close_matches(str(key), sorted(set(candidates)), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_name(path: str, value: Any) -> str | None:
    """The problem with a name that becomes part of a file path, or ``None`` if it is safe.

    Parameters
    ----------
    path : str
        The config key the name comes from (for the message).
    value : Any
        The name.
    """
    s = str(value)
    if not NAME_PATTERN.fullmatch(s) or ".." in s:
        return f"{path} = {s!r}: {_NAME_RULE}"
    return None


def unknown_key_paths(cfg: Mapping[str, Any], schema: type = TbexpConfig,
                      prefix: str = "") -> list[tuple[str, str, list[str]]]:
    """``(prefix, key, known keys)`` of every key of ``cfg`` (recursively) that ``schema`` does not know.

    The one walk of a config against the structured schema (the selected source's own node
    for ``source``); free-form mappings (``analyzers.params``) are not descended into.
    :func:`unknown_keys` and the command line's key check (``tbexp.cli._keys``) word its lines.

    Parameters
    ----------
    cfg : mapping of str to Any
        The config (or one of its sections); a ``hydra`` node is skipped.
    schema : type
        The structured-config dataclass of ``cfg``.
    prefix : str
        The key path of ``cfg``.
    """
    out: list[tuple[str, str, list[str]]] = []
    hints = get_type_hints(schema)
    known = [f.name for f in dataclasses.fields(schema)]
    for k, v in cfg.items():
        if k == "hydra" and prefix == "":
            continue
        if k not in hints:
            out.append((prefix, str(k), known))
            continue
        t: Any = hints[k]
        if prefix == "" and k == "source":  # the selected source's own node (tbexp.sources.registry)
            from ...sources.registry import schema_of

            t = schema_of(v)
        sub = t if isinstance(t, type) and dataclasses.is_dataclass(t) else next(
            (a for a in get_args(t) if isinstance(a, type) and dataclasses.is_dataclass(a)), None)
        if sub is not None and isinstance(v, Mapping):
            out.extend(unknown_key_paths(v, sub, f"{prefix}{k}."))
    return out


def unknown_keys(cfg: Mapping[str, Any], schema: type = TbexpConfig, prefix: str = "") -> list[str]:
    """One line per key of ``cfg`` that the structured-config ``schema`` does not know, with a suggestion.

    Parameters
    ----------
    cfg : mapping of str to Any
        The resolved config (or one of its sections).
    schema : type
        The structured-config dataclass of ``cfg``.
    prefix : str
        The key path of ``cfg`` (for the messages).
    """
    return [f"{p}{k}: unknown key{suggest(k, known)}" for p, k, known in unknown_key_paths(cfg, schema, prefix)]


class _Checker:
    """Collects one line per problem."""

    def __init__(self, cfg: Mapping[str, Any]):
        self.cfg = cfg
        self.errors: list[str] = []

    def get(self, path: str, default: Any = None) -> Any:
        """The value at ``path``; where the config has none, ``default``, else the schema's default."""
        node: Any = self.cfg
        for part in path.split("."):
            if not isinstance(node, Mapping) or part not in node:
                return default_of(path) if default is None else default
            node = node[part]
        return node

    def number(self, path: str, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
               hi_open: bool = False, unit: str = "", integer: bool = False, nullable: bool = False,
               default: Any = None) -> float | None:
        v = self.get(path, default)
        if v is None:
            if not nullable:
                self.errors.append(f"{path}: missing value")
            return None
        u = f" {unit}" if unit else ""
        allowed = _range_text(lo, hi, lo_open, hi_open, unit, integer) + (" or null" if nullable else "")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            try:
                v = float(str(v))
            except ValueError:
                self.errors.append(f"{path} = {v!r}: not a number; must be {allowed}")
                return None
        x = float(v)
        bad = not math.isfinite(x)
        bad = bad or (integer and x != int(x))
        bad = bad or (lo is not None and (x <= lo if lo_open else x < lo))
        bad = bad or (hi is not None and (x >= hi if hi_open else x > hi))
        if bad:
            self.errors.append(f"{path} = {v!r}{u}: must be {allowed}")
            return None
        return x

    def choice(self, path: str, options: Iterable[Any], default: Any = None) -> Any:
        v = self.get(path, default)
        opts = list(options)
        if v not in opts:
            self.errors.append(f"{path} = {v!r}: allowed {' | '.join(map(str, opts))}{suggest(str(v), map(str, opts))}")
            return None
        return v

    def name(self, path: str) -> None:
        if self.get(path, _ABSENT) is _ABSENT and default_of(path) is not None:
            return  # the schema's default (tracking.experiment: tbexp-${study}, the study checked itself)
        v = self.get(path)
        if v is None or str(v) == "":
            self.errors.append(f"{path}: missing value")
            return
        problem = check_name(path, v)
        if problem:
            self.errors.append(problem)


def _range_text(lo, hi, lo_open, hi_open, unit, integer) -> str:
    kind = "an integer" if integer else "a finite number"
    u = f" {unit}" if unit else ""
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '≥'} {lo:g}{u}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '≤'} {hi:g}{u}")
    return kind + (" " + " and ".join(parts) if parts else "")


def _check_fields(ck: _Checker, schema: type, prefix: str = "") -> None:
    """Every field of ``schema`` with a rule (:func:`~.schema.checked`), in the schema's order, nested too."""
    for f in dataclasses.fields(schema):
        path = f"{prefix}{f.name}"
        rule = f.metadata.get("check")
        if rule is None:
            sub = get_type_hints(schema).get(f.name)
            # a nested node, checked in place; a top-level section is checked in its own step
            if isinstance(sub, type) and dataclasses.is_dataclass(sub) and (prefix or f.name not in _SECTIONS):
                _check_fields(ck, sub, f"{path}.")
        elif "number" in rule:
            ck.number(path, **rule["number"])
        elif "choice" in rule:
            ck.choice(path, rule["choice"])
        elif rule.get("name"):
            ck.name(path)


def _check_top(ck: _Checker) -> None:
    _check_fields(ck, TbexpConfig)
    rd = ck.get("runs_dir")
    if rd is not None and str(rd).strip() == "":
        ck.errors.append("runs_dir = '': an empty path; use null for <launch directory>/runs")


def _check_case(ck: _Checker) -> None:
    _check_fields(ck, CaseConfig, "case.")
    angles = ck.get("case.angles_deg")
    if angles is None:
        ck.errors.append("case.angles_deg: missing value")
        return
    if isinstance(angles, (str, bytes)) or not isinstance(angles, Iterable) or not list(angles):
        ck.errors.append(f"case.angles_deg = {angles!r}: a non-empty list of release angles in degrees")
        return
    signs = set()
    for i, a in enumerate(angles):
        x = ck.number(f"case.angles_deg.{i}", lo=-90, hi=90, unit="°", default=a) if not isinstance(a, Mapping) else None
        if x is None:
            continue
        if x == 0:
            ck.errors.append(f"case.angles_deg.{i} = {a!r}°: a release from rest (θ0 = 0) never moves, so it has no "
                             "storage time, no bandwidth and no T-B product; use non-zero angles within ±90°")
            continue
        signs.add(x > 0)
    if len(signs) > 1:
        ck.errors.append(f"case.angles_deg = {list(angles)!r}: release angles of one grid must lie on one side "
                         "(all positive or all negative)")


def _check_source(ck: _Checker) -> None:
    from ...sources.registry import build_params, registry

    reg = registry()
    name = ck.choice("source.name", sorted(set(reg.entries) | set(reg.failed)), default="simulated")
    n_before = len(ck.errors)
    present = ck.get("source") or {}

    def number(key: str, **kw: Any) -> float | None:  # the ranges of the built-in sources' keys, where present
        return ck.number(f"source.{key}", **kw) if key.split(".")[0] in present else None

    duration = number("duration", lo=0, lo_open=True, hi=1e6, unit="s")
    number("settle", lo=0, hi=1e6, unit="s", nullable=True)
    rate = number("rate", lo=0, lo_open=True, hi=1e6, unit="Hz")
    for k, unit in (("release_angle_deg", "°"), ("restitution", ""), ("angle_deg", "°")):
        number(f"noise.{k}", lo=0, unit=unit, nullable=True)
    cutoff = number("cutoff", lo=0, lo_open=True, unit="Hz")
    number("order", lo=1, hi=10, integer=True)
    fps = number("fps", lo=0, lo_open=True, hi=1e5, unit="Hz", nullable=True)
    if name is not None and len(ck.errors) == n_before and not any(e.startswith("source.") for e in ck.errors):
        try:  # the source's own schema (its params dataclass): keys, types, choices; plugins too
            build_params(reg.get(name).name, ck.get("source"))
        except ConfigError as exc:
            ck.errors.append(str(exc))
    if name == "simulated":
        if duration and rate and duration * rate > _MAX_SAMPLES:
            ck.errors.append(f"source.duration × source.rate = {duration * rate:.3g} samples per record: "
                             f"at most {_MAX_SAMPLES:.0e} (shorten the record or lower the rate)")
        if cutoff and rate and cutoff >= rate / 2:
            ck.errors.append(f"source.cutoff = {cutoff:g} Hz: must be below the Nyquist frequency "
                             f"source.rate/2 = {rate / 2:g} Hz")
    elif name in ("video", "csv"):
        root = ck.get("source.root")
        if root in (None, "", "???"):
            ck.errors.append(f"source.root: missing value (the dataset folder, required for source={name})")
        elif not Path(str(root)).expanduser().is_dir():
            ck.errors.append(f"source.root = {str(root)!r}: no such folder")
        if cutoff and fps and cutoff >= fps / 2:
            ck.errors.append(f"source.cutoff = {cutoff:g} Hz: must be below the Nyquist frequency "
                             f"source.fps/2 = {fps / 2:g} Hz")


def _check_analyzers(ck: _Checker) -> None:
    from ...analyzers.registry import registry
    from ...errors import ConfigError

    reg = registry()
    disable = ck.get("analyzers.disable") or ()
    table = reg.table()
    run = ck.get("analyzers.run")
    if not run or isinstance(run, (str, bytes)):
        ck.errors.append(f"analyzers.run = {run!r}: a non-empty list of analyzer names; installed: {sorted(table)}")
    else:
        for i, n in enumerate(run):
            try:  # the registry says why: unknown (did you mean), disabled, or failed to import
                reg.resolve(str(n), disable)
            except ConfigError as exc:
                hint = suggest(str(n), table) if "unknown analyzer" in str(exc) else ""
                ck.errors.append(f"analyzers.run.{i}: {exc}{hint}")
    params = ck.get("analyzers.params") or {}
    if not isinstance(params, Mapping):
        ck.errors.append(f"analyzers.params = {params!r}: a mapping analyzer name → parameters")
        return
    known = set(table) | {e.qualified for e in reg.entries} | set(reg.failed)
    for n, p in params.items():
        if n not in known:
            ck.errors.append(f"analyzers.params.{n}: no such analyzer{suggest(str(n), table)}; installed: {sorted(table)}")
        elif p is not None and not isinstance(p, Mapping):
            ck.errors.append(f"analyzers.params.{n} = {p!r}: a mapping parameter → value")


def _check_tracking(ck: _Checker) -> None:
    if ck.get("tracking") is None:
        return
    uri = ck.get("tracking.uri")
    if uri is not None and not re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", str(uri)):
        ck.errors.append(f"tracking.uri = {uri!r}: expected sqlite:///<absolute path>, http(s)://host:port "
                         "or file:///<path>")
    _check_fields(ck, TrackingConfig, "tracking.")


def _check_figures(ck: _Checker) -> None:
    _check_fields(ck, FiguresConfig, "figures.")


def validate_config(cfg: Mapping[str, Any]) -> None:
    """Check a resolved config (a plain dict); raise :class:`ConfigError` listing every problem.

    Parameters
    ----------
    cfg : mapping
        The resolved config of one job (``case``, ``source``, ``analyzers``, ``tracking``…).

    Raises
    ------
    ConfigError
        One line per problem: the key path, the value and the allowed range or choices.

    Examples
    --------
    >>> from tbexp.experiment.config.validate import validate_config
    >>> cfg = {"case": {"name": "c", "omega0": 4.0, "viscous": 0.01, "friction": 0.0,
    ...                 "length": 0.5, "angles_deg": [3.0]},
    ...        "source": {"name": "simulated", "duration": -1},
    ...        "analyzers": {"run": ["envelope"]}}
    >>> try:
    ...     validate_config(cfg)
    ... except ValueError as exc:
    ...     print(exc)
    source.duration = -1 s: must be a finite number > 0 s and ≤ 1e+06 s
    """
    ck = _Checker(cfg)
    for key in ("case", "source", "analyzers"):
        if not isinstance(cfg.get(key), Mapping):
            ck.errors.append(f"{key}: missing section")
    if ck.errors:
        raise ConfigError("\n".join(ck.errors))
    ck.errors.extend(unknown_keys(cfg, TbexpConfig))
    _check_top(ck)
    _check_case(ck)
    _check_source(ck)
    _check_analyzers(ck)
    _check_tracking(ck)
    _check_figures(ck)
    if ck.errors:
        raise ConfigError("\n".join(ck.errors))
