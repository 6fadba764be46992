"""Test results, their persistence (the cache that makes sweeps resumable) and aggregation."""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import math
import os
import re
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import StoreError

__all__ = ["TestResult", "ResultStore", "ResultStoreError", "aggregate", "failure_groups", "failure_summary", "STAT_SUFFIXES"]

log = logging.getLogger("tbexp")

FORMAT = 2  # result.json layout: {"format", "sha256", "result", "figures": {name: {"file", "sha256"}}}


class ResultStoreError(StoreError, OSError):
    """The result store cannot be written (read-only folder, disk full…): a :class:`~tbexp.errors.StoreError`."""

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
    """Completed tests on disk, one JSON file (+ PNGs) per test, written atomically and checksummed.

    A test is persisted the moment it completes; a rerun with the same key reuses it. Every
    entry carries the SHA-256 of its result and of each figure: an entry that does not verify
    (a damaged disk, a hand-edited file, a torn write) is reported and recomputed, never
    trusted. Nothing depends on file times. Job manifests (``<root>/../jobs/<job key>.json``:
    the resolved config and the keys of its tests) let ``tbexp store rebuild`` relog a job.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.jobs_dir = self.root.parent / "jobs"
        self.damaged: list[str] = []  # keys of entries found damaged (and so recomputed)

    def _dir(self, key: str) -> Path:
        return self.root / key[:2] / key

    def keys(self) -> list[str]:
        """Every key with an entry on disk (verified or not)."""
        return sorted(p.parent.name for p in self.root.glob("*/*/result.json"))

    def get(self, key: str) -> TestResult | None:
        """The verified result of ``key``; ``None`` when absent or damaged (then recompute).

        Parameters
        ----------
        key : str
            The test's key.
        """
        f = self._dir(key) / "result.json"
        if not f.is_file():
            return None
        found = self._load(key)
        if isinstance(found, str):
            self.damaged.append(key)
            log.warning("tbexp: cached result %s is damaged (%s): recomputing it", f, found)
            return None
        return found

    def _load(self, key: str) -> TestResult | str:
        """The entry of ``key``, read and checked, or what is wrong with it."""
        try:
            return self._read(key)
        except (OSError, ValueError, TypeError, KeyError) as exc:
            return f"{type(exc).__name__}: {exc}"

    def _read(self, key: str) -> TestResult:
        d = self._dir(key)
        doc = json.loads((d / "result.json").read_text())
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ValueError("not a checksummed entry (an older tbexp or a foreign file)")
        payload = doc["result"]
        if _sha(_canonical(payload)) != doc["sha256"]:
            raise ValueError("checksum mismatch of the result")
        if payload.get("key") != key:
            raise ValueError(f"entry holds key {payload.get('key')!r}")
        figs = {}
        for name, meta in doc["figures"].items():
            png = (d / meta["file"]).read_bytes()
            if _sha(png) != meta["sha256"]:
                raise ValueError(f"checksum mismatch of figure {name!r}")
            figs[name] = png
        payload = dict(payload)
        payload.pop("figure_names", None)
        return TestResult(**payload, figures=figs)

    def verify(self, key: str) -> str | None:
        """``None`` if the entry of ``key`` (as in :meth:`get`) is whole, else what is wrong with it."""
        found = self._load(key)
        return found if isinstance(found, str) else None

    def put(self, result: TestResult) -> None:
        """Persist one result atomically (the JSON last: a result is complete or absent).

        Parameters
        ----------
        result : TestResult
            The completed (or failed) test, with its figures.
        """
        d = self._dir(result.key)
        try:
            d.mkdir(parents=True, exist_ok=True)
            figs = {}
            for i, (n, png) in enumerate(sorted(result.figures.items())):
                fname = f"figure-{i:02d}.png"  # never the figure's name: names do not become paths
                _atomic_write(d / fname, png)
                figs[n] = {"file": fname, "sha256": _sha(png)}
            payload = json.loads(json.dumps(result.to_json(), default=_json_default))
            doc = {"format": FORMAT, "sha256": _sha(_canonical(payload)), "result": payload, "figures": figs}
            _atomic_write(d / "result.json", json.dumps(doc).encode())
        except OSError as exc:
            raise ResultStoreError(
                exc.errno, f"cannot persist test {result.test_id} in {d}: {exc.strerror or exc}"
            ) from None

    def put_job(self, job_key: str, manifest: Mapping[str, Any]) -> None:
        """Record which tests make up a job (what ``tbexp store rebuild`` relogs).

        Parameters
        ----------
        job_key : str
            The job's key.
        manifest : mapping of str to Any
            The job's config and the keys of its tests and curves.
        """
        try:
            self.jobs_dir.mkdir(parents=True, exist_ok=True)
            body = json.loads(json.dumps(dict(manifest), default=_json_default))
            doc = {"format": FORMAT, "sha256": _sha(_canonical(body)), "job": body}
            _atomic_write(self.jobs_dir / f"{job_key}.json", json.dumps(doc).encode())
        except OSError as exc:
            raise ResultStoreError(exc.errno, f"cannot record job {job_key} in {self.jobs_dir}: {exc.strerror or exc}") from None

    def jobs(self) -> dict[str, dict]:
        """The verified job manifests by job key (damaged ones are left out and reported)."""
        out = {}
        for f in sorted(self.jobs_dir.glob("*.json")):
            try:
                doc = json.loads(f.read_text())
                if _sha(_canonical(doc["job"])) != doc["sha256"]:
                    raise ValueError("checksum mismatch")
                out[f.stem] = doc["job"]
            except (OSError, ValueError, TypeError, KeyError) as exc:
                log.warning("tbexp: job manifest %s is damaged (%s): skipped", f, exc)
        return out

    def check_writable(self) -> None:
        """Raise :class:`ResultStoreError` now, before any test, if results could not be written."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            probe = self.root / f".write-probe-{os.getpid()}"
            _atomic_write(probe, b"ok")
            probe.unlink()
        except OSError as exc:
            raise ResultStoreError(exc.errno, f"the result store {self.root} is not writable: {exc.strerror or exc}") from None


def _canonical(payload: Any) -> bytes:
    return json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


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
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def aggregate(results: Iterable[TestResult], required: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Per angle: mean, sample standard deviation (ddof = 1) and count of every metric.

    Only the tests whose required stages succeeded enter the statistics: by default every
    stage (loading, every analyzer that ran, the timeout), so a test that failed anywhere
    contributes nothing; ``required`` narrows it to some analyzers/stages (``"source"`` and
    ``"timeout"`` always count). ``<metric>_n`` is the number of values actually aggregated;
    ``tests_ok`` and ``tests_failed`` count whole tests.

    Parameters
    ----------
    results : iterable of TestResult
        The tests (any cases and angles).
    required : iterable of str, optional
        The analyzers/stages whose success admits a test (default: all of them).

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

    Parameters
    ----------
    results : iterable of TestResult
        The tests; the successful ones are ignored.
    first : int
        How many test ids to keep per reason.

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
            path = r.info.get("path")
            groups.setdefault(_reason(stage, str(msg)), []).append(r.test_id + (f" ({Path(path).name})" if path else ""))
    out = [(reason, len(ids), ids[:first]) for reason, ids in groups.items()]
    return sorted(out, key=lambda g: (-g[1], g[0]))


def failure_summary(results: Iterable[TestResult], first: int = 3, max_reasons: int = 10) -> str:
    """Printable summary of the failed tests: one line per reason with its count and first ids.

    Parameters
    ----------
    results, first : iterable of TestResult, int
        As in :func:`failure_groups`.
    max_reasons : int
        How many reasons to show (the rest is counted in one line).
    """
    results = list(results)
    failed = [r for r in results if not r.ok]
    if not failed:
        return ""
    groups = failure_groups(failed, first)
    lines = [f"FAILED: {len(failed)} of {len(results)} tests, by reason:"]
    for reason, n, ids in groups[:max_reasons]:
        more = f", … {n - len(ids)} more" if n > len(ids) else ""
        lines.append(f"  {n:4d} × {reason[:300]}  [{', '.join(ids)}{more}]")
    if len(groups) > max_reasons:
        lines.append(f"  … and {len(groups) - max_reasons} more reasons (see tests.csv in MLflow)")
    return "\n".join(lines)


def results_table(results: Iterable[TestResult]) -> list[dict[str, Any]]:
    """Flat rows, one per test: identity, ok, metrics and the first error.

    Parameters
    ----------
    results : iterable of TestResult
        The tests.
    """
    rows = []
    for r in sorted(results, key=lambda r: (r.case, r.theta0_deg, r.repeat)):
        row: dict[str, Any] = {"case": r.case, "theta0_deg": r.theta0_deg, "repeat": r.repeat + 1, "ok": r.ok}
        row.update({k: v for k, v in r.info.items()
                    if (isinstance(v, (int, float, str, bool)) or v is None) and k != "figure_code"})
        row.update(r.metrics)
        row["error"] = "; ".join(f"{k}: {v}" for k, v in r.errors.items())
        rows.append(row)
    return rows
