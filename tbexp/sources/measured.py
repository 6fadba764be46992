"""The ``video`` and ``csv`` sources: a study's recordings on disk, as found there.

The folder layout and the sidecar calibration are those of :mod:`tbexp.sources.dataset`
(``ROOT/<case>/<angle>deg/<repeat>.<mp4|csv>``). Every recording found becomes a test
(the repeats of an angle are what is on disk, eight in the paper); an empty angle folder
is a failed test, recorded with its reason. The case config provides the model for the
input energy and the pendulum length for the pixel → angle conversion.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

from ..model.cases import case_model
from ..record import Record
from .base import TestSpec, file_digest
from .params import CsvParams, MeasuredParams, VideoParams
from .registry import build_params

__all__ = ["VideoSource", "CsvSource"]


@lru_cache(maxsize=4096)
def _digest(path: str, size: int, mtime_ns: int) -> str:
    return file_digest(path)


def _content_key(path: str) -> str:
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    if os.path.isdir(path):
        return "folder"
    return _digest(path, st.st_size, st.st_mtime_ns)


class _DatasetSource:
    name = "dataset"
    kind: str | None = None  # restrict to "video" or "csv" files (None: both)
    params = MeasuredParams

    def __init__(self, *, source_cfg: Mapping[str, Any], case_cfg: Mapping[str, Any], repeats: int, seed: int):
        from .dataset import discover

        self.settings = build_params(type(self).params, source_cfg)  # errors name source.<key>
        self.cfg = {"name": self.name, **dataclasses.asdict(self.settings)}
        self.case_cfg = dict(case_cfg)
        self.model = case_model(self.case_cfg)
        root = self.settings.root
        if not root:
            raise ValueError(f"source.root: the folder of the recordings is required for source={self.name}")
        self.root = os.path.abspath(os.path.expanduser(str(root)))
        self.entries = [e for e in discover(self.root, str(self.case_cfg["name"]))
                        if self.kind is None or e.kind in (self.kind, "empty")]
        if not any(e.repeat is not None for e in self.entries):
            from .dataset import format_skipped, scan

            _, skipped = scan(self.root, str(self.case_cfg["name"]))
            other = [e.path for e in discover(self.root, str(self.case_cfg["name"])) if e.kind not in (self.kind, "empty")]
            skipped = skipped + [(p, f"not a {self.kind} recording (source={self.name})") for p in other]
            raise ValueError(f"source.root: no {self.kind or ''} recordings for case {self.case_cfg['name']!r} under "
                             f"{self.root}" + (f"; skipped:\n{format_skipped(skipped, self.root)}" if skipped else ""))

    def _overrides(self) -> dict[str, Any]:
        ov: dict[str, Any] = {"length": self.model.length}
        for key in ("fps", "confirm_fps", "cutoff"):
            if self.cfg.get(key) is not None:
                ov[key] = self.cfg[key]
        ov.update(self.settings.calibration)
        return ov

    def tests(self) -> list[TestSpec]:
        out: list[TestSpec] = []
        count: dict[float, int] = {}
        for e in self.entries:
            k = count.get(e.theta0_deg, 0)
            count[e.theta0_deg] = k + 1
            out.append(TestSpec(case=e.case, theta0_deg=e.theta0_deg, repeat=k, path=e.path,
                                extra={"repeat_name": e.repeat}))
        return out

    def _entry(self, spec: TestSpec):
        for e in self.entries:
            if e.path == spec.path:
                return e
        raise ValueError(f"{spec.path}: not a recording of this study")

    def fingerprint(self, spec: TestSpec) -> Mapping[str, Any]:
        e = self._entry(spec)
        return {"file": _content_key(e.path), "calibration": dict(e.calibration), "overrides": self._overrides(),
                "case": self.case_cfg, "test": [spec.case, spec.theta0_deg, spec.extra.get("repeat_name")]}

    def load(self, spec: TestSpec) -> Record:
        from .dataset import load_entry

        rec = load_entry(self._entry(spec), **self._overrides())
        # released from rest: the first measured angle is the release angle (input energy)
        info = dict(rec.meta.get("info") or {})
        if self.settings.sanity:
            from .sanity import check_measured

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                report = check_measured(rec, self.model, path=spec.path,
                                        tolerance=self.settings.frequency_tolerance,
                                        unsettled=self.settings.unsettled)
            info.update(report.info())
            for w in caught:
                info["sanity_warning"] = str(w.message)
                print(f"warning: {w.message}", file=sys.stderr)
        return rec.replace(meta={"model": self.model, "theta0": float(rec.theta[0]),
                                 "theta0_nominal_deg": spec.theta0_deg, "repeat": spec.repeat, "info": info})


class VideoSource(_DatasetSource):
    """Videos (and csv files) under ``source.root`` in the dataset layout."""

    name = "video"
    kind = None
    params = VideoParams


class CsvSource(_DatasetSource):
    """Csv time series under ``source.root`` in the dataset layout."""

    name = "csv"
    kind = "csv"
    params = CsvParams
