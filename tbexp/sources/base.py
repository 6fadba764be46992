"""The source protocol: what turns (case, angle, repeat) into a :class:`~tbexp.record.Record`.

A source is built from its config (``conf/source/*.yaml``), the case config and the
study seed, and provides

- ``tests() -> list[TestSpec]``: the tests of the study (angles × repeats for a
  simulation, what is found on disk for measurements);
- ``load(spec) -> Record``: one test's record (raise an exception naming the file /
  frame on bad input: the runner records it and goes on);
- ``fingerprint(spec) -> dict``: everything that determines the record (for the
  cache key): the resolved parameters and seed, or the input file's content hash.

Sources are discovered through the ``tbexp.sources`` entry-point group
(:mod:`tbexp.sources.registry`); a source class names its parameter dataclass in
``params``, which is its config schema (``schema/source/<name>``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from .registry import GROUP as SOURCE_GROUP

__all__ = ["TestSpec", "Source", "SOURCE_GROUP", "make_source", "file_digest"]


@dataclass(frozen=True)
class TestSpec:
    """One test of a study."""

    __test__ = False  # not a pytest class

    case: str
    theta0_deg: float  # nominal release angle (the grid's)
    repeat: int  # 0-based repeat index within the angle
    path: str | None = None  # measured tests: the input file
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def test_id(self) -> str:
        return f"{self.case}/{self.theta0_deg:g}deg/rep{self.repeat + 1:02d}"


class Source(Protocol):
    name: str
    params: type  # the parameter dataclass: the config schema of source=<name>

    def tests(self) -> list[TestSpec]: ...

    def load(self, spec: TestSpec) -> Any: ...

    def fingerprint(self, spec: TestSpec) -> Mapping[str, Any]: ...


def file_digest(path: str | Path, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file's content (cache keys of measured tests)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            b = fh.read(chunk)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def make_source(source_cfg: Mapping[str, Any], case_cfg: Mapping[str, Any], *, repeats: int, seed: int) -> Source:
    """Build the source named ``source_cfg['name']`` through the ``tbexp.sources`` registry.

    See :func:`tbexp.sources.registry.make_source` (the config is validated against the
    source's params dataclass first).
    """
    from .registry import make_source as _make

    return _make(source_cfg, case_cfg, repeats=repeats, seed=seed)
