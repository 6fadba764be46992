"""Test results, their persistence (the cache that makes sweeps resumable) and aggregation."""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

__all__ = ["TestResult", "ResultStore", "StoreError", "aggregate", "STAT_SUFFIXES"]


class StoreError(OSError):
    """The result store cannot be written (read-only folder, disk full…)."""

STAT_SUFFIXES = ("mean", "std", "n")


@dataclass
class TestResult:
    """One test: its identity, metrics, failure reasons and timings."""

    __test__ = False  # not a pytest class

    case: str
    theta0_deg: float
    repeat: int
    key: str  # cache key: hash of everything that determines the result
    metrics: dict[str, float] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)  # stage/analyzer -> reason
    info: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)  # s: load, analysis, figures
    figures: dict[str, bytes] = field(default_factory=dict, repr=False)  # PNG bytes

    @property
    def ok(self) -> bool:
        return not self.errors

    @property
    def test_id(self) -> str:
        return f"{self.case}/{self.theta0_deg:g}deg/rep{self.repeat + 1:02d}"

    def to_json(self) -> dict:
        d = asdict(self)
        d.pop("figures")
        d["figure_names"] = sorted(self.figures)
        return d


class ResultStore:
    """Completed tests on disk, one JSON file (+ PNGs) per test, written atomically.

    A test is persisted the moment it completes; a rerun with the same key reuses it.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def _dir(self, key: str) -> Path:
        return self.root / key[:2] / key

    def get(self, key: str) -> TestResult | None:
        d = self._dir(key)
        f = d / "result.json"
        if not f.is_file():
            return None
        try:
            data = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            return None  # a torn write from a killed job: recompute
        names = data.pop("figure_names", [])
        figs = {}
        for n in names:
            p = d / f"{n}.png"
            if not p.is_file():
                return None
            figs[n] = p.read_bytes()
        return TestResult(**data, figures=figs)

    def put(self, result: TestResult) -> None:
        """Persist one result atomically (the JSON last: a result is complete or absent)."""
        d = self._dir(result.key)
        try:
            d.mkdir(parents=True, exist_ok=True)
            for n, png in result.figures.items():
                _atomic_write(d / f"{n}.png", png)
            _atomic_write(d / "result.json", json.dumps(result.to_json(), default=_json_default).encode())
        except OSError as exc:
            raise StoreError(
                exc.errno, f"cannot persist test {result.test_id} in {d}: {exc.strerror or exc}"
            ) from None

    def check_writable(self) -> None:
        """Raise :class:`StoreError` now, before any test, if results could not be written."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            probe = self.root / ".write-probe"
            _atomic_write(probe, b"ok")
            probe.unlink()
        except OSError as exc:
            raise StoreError(exc.errno, f"the result store {self.root} is not writable: {exc.strerror or exc}") from None


def _json_default(o: Any):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def aggregate(results: Iterable[TestResult]) -> list[dict[str, Any]]:
    """Per angle: mean, sample standard deviation (ddof = 1) and count of every metric.

    Only the tests that produced a metric enter its statistics (``<metric>_n`` says how
    many); ``tests_ok`` and ``tests_failed`` count whole tests.

    Returns
    -------
    list of dict
        One row per (case, angle), sorted by angle: ``case``, ``theta0_deg``, ``tests``,
        ``tests_ok``, ``tests_failed`` and ``<metric>_mean``, ``<metric>_std``, ``<metric>_n``.
    """
    groups: dict[tuple[str, float], list[TestResult]] = {}
    for r in results:
        groups.setdefault((r.case, r.theta0_deg), []).append(r)
    rows = []
    for (case, ang), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1])):
        row: dict[str, Any] = {
            "case": case,
            "theta0_deg": ang,
            "tests": len(rs),
            "tests_ok": sum(r.ok for r in rs),
            "tests_failed": sum(not r.ok for r in rs),
        }
        names = sorted({m for r in rs for m in r.metrics})
        for m in names:
            vals = np.array([r.metrics[m] for r in rs if m in r.metrics and math.isfinite(r.metrics[m])])
            row[f"{m}_n"] = int(vals.size)
            row[f"{m}_mean"] = float(vals.mean()) if vals.size else float("nan")
            row[f"{m}_std"] = float(vals.std(ddof=1)) if vals.size > 1 else 0.0 if vals.size else float("nan")
        rows.append(row)
    return rows


def results_table(results: Iterable[TestResult]) -> list[Mapping[str, Any]]:
    """Flat rows, one per test: identity, ok, metrics and the first error."""
    rows = []
    for r in sorted(results, key=lambda r: (r.case, r.theta0_deg, r.repeat)):
        row = {"case": r.case, "theta0_deg": r.theta0_deg, "repeat": r.repeat + 1, "ok": r.ok}
        row.update({k: v for k, v in r.info.items() if isinstance(v, (int, float, str, bool)) or v is None})
        row.update(r.metrics)
        row["error"] = "; ".join(f"{k}: {v}" for k, v in r.errors.items())
        rows.append(row)
    return rows
