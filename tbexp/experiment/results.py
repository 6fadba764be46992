"""Test results, their persistence (the cache that makes sweeps resumable) and aggregation."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

__all__ = ["TestResult", "ResultStore", "StoreError", "aggregate", "failure_groups", "failure_summary", "STAT_SUFFIXES"]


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
    tracebacks: dict[str, str] = field(default_factory=dict, repr=False)  # stage/analyzer -> full traceback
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


def aggregate(results: Iterable[TestResult], required: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Per angle: mean, sample standard deviation (ddof = 1) and count of every metric.

    Only the tests whose required stages succeeded enter the statistics: by default every
    stage (loading, every analyzer that ran, the timeout), so a test that failed anywhere
    contributes nothing; ``required`` narrows it to some analyzers/stages (``"source"`` and
    ``"timeout"`` always count). ``<metric>_n`` is the number of values actually aggregated;
    ``tests_ok`` and ``tests_failed`` count whole tests.

    Returns
    -------
    list of dict
        One row per (case, angle), sorted by angle: ``case``, ``theta0_deg``, ``tests``,
        ``tests_ok``, ``tests_failed`` and ``<metric>_mean``, ``<metric>_std``, ``<metric>_n``.

    Examples
    --------
    >>> ok = TestResult("c", 5.0, 0, "k0", metrics={"bandwidth": 1.0})
    >>> bad = TestResult("c", 5.0, 1, "k1", metrics={"bandwidth": 3.0}, errors={"qdrift": "boom"})
    >>> row = aggregate([ok, bad])[0]
    >>> row["bandwidth_n"], row["bandwidth_mean"], row["tests_failed"]
    (1, 1.0, 1)
    """
    need = None if required is None else set(required) | {"source", "timeout"}

    def counts(r: TestResult) -> bool:
        return r.ok if need is None else not (set(r.errors) & need)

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
        used = [r for r in rs if counts(r)]
        names = sorted({m for r in rs for m in r.metrics})
        for m in names:
            vals = np.array([r.metrics[m] for r in used if m in r.metrics and math.isfinite(r.metrics[m])])
            row[f"{m}_n"] = int(vals.size)
            row[f"{m}_mean"] = float(vals.mean()) if vals.size else float("nan")
            row[f"{m}_std"] = float(vals.std(ddof=1)) if vals.size > 1 else 0.0 if vals.size else float("nan")
        rows.append(row)
    return rows


_NOISE = re.compile(r" \((?:at|after) [^()]*(?:\([^()]*\)[^()]*)*\)")


def _reason(stage: str, message: str) -> str:
    """A failure reason without its location and duration (so equal failures group together)."""
    return f"{stage}: {_NOISE.sub('', message)}"


def failure_groups(results: Iterable[TestResult], first: int = 3) -> list[tuple[str, int, list[str]]]:
    """Failures grouped by reason: ``(reason, count, first test ids)``, most frequent first.

    A skipped analyzer (its dependency failed) is not a reason of its own.

    Examples
    --------
    >>> rs = [TestResult("c", 5.0, i, f"k{i}", errors={"qdrift": "ValueError: x (at /p/q.py:3 in f)"})
    ...       for i in range(4)]
    >>> failure_groups(rs, first=2)
    [('qdrift: ValueError: x', 4, ['c/5deg/rep01', 'c/5deg/rep02'])]
    """
    groups: dict[str, list[str]] = {}
    for r in sorted(results, key=lambda r: (r.case, r.theta0_deg, r.repeat)):
        for stage, msg in r.errors.items():
            if str(msg).startswith("skipped:"):
                continue
            groups.setdefault(_reason(stage, str(msg)), []).append(r.test_id)
    out = [(reason, len(ids), ids[:first]) for reason, ids in groups.items()]
    return sorted(out, key=lambda g: (-g[1], g[0]))


def failure_summary(results: Iterable[TestResult], first: int = 3, max_reasons: int = 10) -> str:
    """Printable summary of the failed tests: one line per reason with its count and first ids."""
    results = list(results)
    failed = [r for r in results if not r.ok]
    if not failed:
        return ""
    groups = failure_groups(failed, first)
    lines = [f"{len(failed)} of {len(results)} tests failed:"]
    for reason, n, ids in groups[:max_reasons]:
        more = f", … {n - len(ids)} more" if n > len(ids) else ""
        lines.append(f"  {n:4d} × {reason[:300]}  [{', '.join(ids)}{more}]")
    if len(groups) > max_reasons:
        lines.append(f"  … and {len(groups) - max_reasons} more reasons (see tests.csv in MLflow)")
    return "\n".join(lines)


def results_table(results: Iterable[TestResult]) -> list[Mapping[str, Any]]:
    """Flat rows, one per test: identity, ok, metrics and the first error."""
    rows = []
    for r in sorted(results, key=lambda r: (r.case, r.theta0_deg, r.repeat)):
        row = {"case": r.case, "theta0_deg": r.theta0_deg, "repeat": r.repeat + 1, "ok": r.ok}
        row.update({k: v for k, v in r.info.items()
                    if (isinstance(v, (int, float, str, bool)) or v is None) and k != "figure_code"})
        row.update(r.metrics)
        row["error"] = "; ".join(f"{k}: {v}" for k, v in r.errors.items())
        rows.append(row)
    return rows
