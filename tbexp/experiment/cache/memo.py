"""The rerun memo: a multirun that changed nothing is answered without composing or running it.

A cached rerun of a study (every test in the result cache, every run in MLflow) still costs
the Python start-up, the imports of Hydra, OmegaConf, numpy and MLflow and one Hydra
composition per job, only to find that there is nothing to do. Like ``make``'s "nothing to
be done" or ccache's direct mode, the end of a successful multirun writes a small memo
(``<runs_dir>/memo/<argv hash>.json``) holding everything that can change what a rerun of
the same command would do (:func:`key`) and the state of the stores after the run
(:func:`outputs_state`). ``tbexp -m ...`` checks it before it imports anything heavy; when
every part matches, it prints the previous run's summary and one line saying that nothing
changed and nothing ran, and exits 0. Anything else takes the normal path. docs/sweeps.md
("Reruns that change nothing") lists what the memo covers and when none is written.

The module uses the standard library only (it runs before Hydra and numpy are imported).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .memo_key import RERUN_ENV, Snapshot, _sha, _stat, code_digest, configs_digest, key, outputs_state

__all__ = ["RERUN_ENV", "FORMAT", "Snapshot", "SWEEP_END", "memo_file", "guess_runs_dir", "key", "lookup",
           "forget", "record", "outputs_state", "hit_text", "rerun_mode", "configs_digest", "code_digest"]

FORMAT = 1
MEMO_DIR = "memo"


#: launchers whose jobs are the sweep's jobs, run once each, nothing else (a rerun does the same)
LAUNCHERS = ("hydra._internal.core_plugins.basic_launcher.BasicLauncher",
             "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher")
SWEEPERS = ("hydra._internal.core_plugins.basic_sweeper.BasicSweeper",)
#: resolvers whose value depends only on the config and the environment
RESOLVERS = {"oc.env", "env", "oc.select", "oc.decode", "oc.create", "oc.deprecated", "oc.dict.keys",
             "oc.dict.values", "tbexp.runs_dir", "hydra"}
#: the jobs' result-cache manifests are those written since the run started (less this margin)
MARGIN_NS = 2_000_000_000

#: filled by the sweep's tracking callback when the sweep summary was logged (the launching process)
SWEEP_END: dict[str, Any] = {}

_RESOLVER = re.compile(r"\$\{\s*([A-Za-z_][\w.]*)\s*:")


def rerun_mode(env: Mapping[str, str] | None = None) -> str:
    """``"memo"`` (the default) or ``"full"`` from ``TBEXP_RERUN``; another value is a ``ValueError``."""
    value = (os.environ if env is None else env).get(RERUN_ENV, "").strip().lower()
    if value in ("", "auto", "memo"):
        return "memo"
    if value == "full":
        return "full"
    raise ValueError(f"{RERUN_ENV}={value!r}: expected 'full' (always the normal path) or unset")


# --- where the memo is ----------------------------------------------------------------------
def guess_runs_dir(args: Sequence[str], cwd: str) -> Path | None:
    """The ``runs/`` folder the command uses, from its overrides alone (``None``: cannot tell).

    ``runs_dir=X`` (the last one wins, as in Hydra) or ``<cwd>/runs``; a value with an
    interpolation cannot be told without composing. A ``runs_dir`` set in a config file is
    found by the run (which then writes no memo, since it could not be found again).
    """
    value: str | None = None
    for a in args:
        m = re.fullmatch(r"\+{0,2}runs_dir=(.*)", a)
        if m:
            value = m.group(1).strip().strip("'\"")
    if value is not None and "${" in value:
        return None
    if value in (None, "", "null", "None"):
        return (Path(cwd) / "runs").resolve()
    p = Path(value).expanduser()
    return (p if p.is_absolute() else Path(cwd) / p).resolve()


def memo_file(args: Sequence[str], cwd: str) -> Path | None:
    """``<runs_dir>/memo/<hash of the command line and folder>.json`` (``None``: no runs folder known)."""
    rd = guess_runs_dir(args, cwd)
    return None if rd is None else rd / MEMO_DIR / f"{_sha([list(args), cwd])}.json"


def _sqlite_path(uri: str) -> Path | None:
    if not uri.startswith("sqlite:///"):
        return None
    return Path(uri[len("sqlite:///"):].split("?", 1)[0])


def _local_dir(location: str | None) -> Path | None:
    if not location:
        return None
    if location.startswith("file://"):
        from urllib.parse import unquote, urlparse

        return Path(unquote(urlparse(location).path))
    return None if "://" in location else Path(location)


def _store_paths(runs_dir: Path, uri: str, artifacts: Path, cache_keys: Sequence[str]) -> tuple[list, list]:
    db = _sqlite_path(uri)
    assert db is not None
    paths = [str(db)] + [f"{db}{suffix}" for suffix in ("-wal", "-shm", "-journal")]
    tests = runs_dir / "cache" / "tests"
    for k in cache_keys:
        paths += [str(tests / k[:2] / k), str(tests / k[:2] / k / "result.json")]
    listings = [str(artifacts), str(tests)] + sorted({str(tests / k[:2]) for k in cache_keys})
    if artifacts.is_dir():
        listings += [str(artifacts / n) for n in sorted(os.listdir(artifacts))]
    return paths, listings


# --- the check ----------------------------------------------------------------------------------
def lookup(snap: Snapshot) -> tuple[dict | None, str]:
    """The memo of this command if everything still matches, and why not otherwise.

    Returns
    -------
    memo : dict or None
        The memo (``None``: take the normal path).
    reason : str
        ``"hit"`` or what differs ("no memo", "configs changed", "the stores changed"...).
    """
    f = memo_file(snap.args, snap.cwd)
    if f is None:
        return None, "runs_dir is not known before composing"
    try:
        doc = json.loads(f.read_text())
    except FileNotFoundError:
        return None, "no memo"
    except (OSError, ValueError) as exc:
        return None, f"memo unreadable ({type(exc).__name__})"
    try:
        if doc.get("format") != FORMAT or doc.get("args") != snap.args or doc.get("cwd") != snap.cwd:
            return None, "another command"
        parts = key(snap, doc["config_dirs"])
        for name, value in parts.items():
            if doc["key"].get(name) != value:
                return None, {"command": "another command", "python": "another Python or sys.path",
                              "env": "the environment changed", "configs": "a config file changed",
                              "code": "the code of tbexp or a plugin changed",
                              "stack": "the installed packages changed"}.get(name, f"{name} changed")
        if outputs_state(doc["paths"], doc["listings"]) != doc["outputs"]:
            return None, "the stores changed (MLflow store, artifacts or result cache)"
    except Exception as exc:  # noqa: BLE001 - any doubt: the normal path
        return None, f"memo check failed ({type(exc).__name__}: {exc})"
    return doc, "hit"


def forget(snap: Snapshot) -> None:
    """Remove this command's memo (the normal path runs: only its own success writes a new one)."""
    f = memo_file(snap.args, snap.cwd)
    if f is not None:
        with contextlib.suppress(OSError):
            f.unlink()


def hit_text(doc: Mapping[str, Any]) -> str:
    """What a hit prints: the previous run's summary and the line that says nothing ran."""
    when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(doc.get("written", 0))))
    lines = list(doc.get("summary") or [])
    lines.append(f"tbexp: nothing changed since {when} (same command, configs, code, environment and stores): "
                 f"nothing ran; {RERUN_ENV}=full reruns the normal path")
    return "\n".join(lines)


# --- writing it ---------------------------------------------------------------------------------
def _used_resolvers(unresolved: Any) -> set[str]:
    found: set[str] = set()

    def walk(x: Any) -> None:
        if isinstance(x, dict):
            for k, v in x.items():
                walk(k)
                walk(v)
        elif isinstance(x, (list, tuple)):
            for v in x:
                walk(v)
        elif isinstance(x, str):
            found.update(_RESOLVER.findall(x))

    walk(unresolved)
    return found


def _job_summary_lines(job_dir: Path) -> list[str]:
    """The job's INFO messages of the ``tbexp`` logger in its ``tbexp.log`` (its table, its MLflow run)."""
    head = re.compile(r"^\[[^\]]*\]\[([^\]]*)\]\[(\w+)\] - (.*)$")
    records: list[tuple[str, str, list[str]]] = []
    for line in (job_dir / "tbexp.log").read_text(errors="replace").splitlines():
        m = head.match(line)
        if m:
            records.append((m.group(1), m.group(2), [m.group(3)]))
        elif records:
            records[-1][2].append(line)
    out = []
    for name, level, text in records:
        if name == "tbexp" and level == "INFO" and not text[0].startswith(("timings (s):", "tbexp sweep run")):
            out.extend(text)
    return out


def _job_order(job_dir: str) -> tuple[int, str]:
    name = Path(job_dir).name
    return (int(name), job_dir) if name.isdigit() else (-1, job_dir)


def _cache_keys(runs_dir: Path, since_ns: int, jobs: int) -> list[str] | None:
    """The result-cache keys of the jobs this run wrote (their manifests in ``cache/jobs``)."""
    keys: list[str] = []
    found = 0
    d = runs_dir / "cache" / "jobs"
    for f in sorted(d.glob("*.json")) if d.is_dir() else []:
        st = _stat(f)
        if st is None or st[2] < since_ns:
            continue
        doc = json.loads(f.read_text()).get("job") or {}
        found += 1
        for part in ("tests", "curve", "curve_measured"):
            keys += [str(k) for k in doc.get(part) or []]
    return sorted(set(keys)) if found == jobs else None


def why_not(sweep: Mapping[str, Any], outcomes: Sequence[Mapping[str, Any]], snap: Snapshot) -> str | None:  # noqa: C901
    """Why this run writes no memo (``None``: it may). ``sweep`` is what the multirun's start recorded."""
    if not sweep:
        return "not a multirun"
    if sweep.get("sweeper") not in SWEEPERS:
        return f"sweeper {sweep.get('sweeper')} (only the basic sweeper reruns the same jobs)"
    if sweep.get("launcher") not in LAUNCHERS:
        return f"launcher {sweep.get('launcher')}"
    if sweep.get("verbose"):
        return "hydra.verbose"
    if sweep.get("force"):
        return "force=true"
    bad = _used_resolvers(sweep.get("unresolved")) - RESOLVERS
    if bad:
        return f"the config uses resolvers {sorted(bad)} (their values may change between runs)"
    if not sweep.get("tracking_enabled") or _sqlite_path(str(sweep.get("uri", ""))) is None:
        return "tracking off or not a local SQLite store"
    if guess_runs_dir(snap.args, snap.cwd) != Path(str(sweep.get("runs_dir"))).resolve():
        return "runs_dir is set where the command line does not show it"
    if not outcomes or sweep.get("jobs") not in (None, len(outcomes)):
        return "the number of jobs is unknown"
    for o in outcomes:
        if o.get("code") != 0:
            return "a job did not succeed"
        if o.get("source") != "simulated":
            return f"source {o.get('source')!r} reads files (only simulated sweeps are memoised)"
        if o.get("runs_dir") != str(Path(str(sweep.get("runs_dir"))).resolve()) or o.get("store") != sweep.get("uri"):
            return "a job used another runs folder or tracking store than the sweep"
    if not SWEEP_END.get("ok") or SWEEP_END.get("uri") != sweep.get("uri"):
        return "the sweep summary was not logged"
    if _local_dir(SWEEP_END.get("artifacts")) is None:
        return "the artifacts are not in a local folder"
    return None


def record(snap: Snapshot, sweep: Mapping[str, Any], outcomes: Sequence[Mapping[str, Any]]) -> tuple[Path | None, str]:
    """Write the memo of a successful multirun; ``(file, "written")`` or ``(None, why not)``.

    Parameters
    ----------
    snap : Snapshot
        The command, taken when it started.
    sweep : mapping
        What the multirun's start recorded: ``sweeper``, ``launcher``, ``verbose``, ``force``,
        ``unresolved`` (the config before interpolation), ``tracking_enabled``, ``uri``,
        ``runs_dir``, ``config_dirs``, ``jobs``.
    outcomes : sequence of mapping
        The jobs' outcomes (``code``, ``source``, ``job_dir``).
    """
    reason = why_not(sweep, outcomes, snap)
    if reason is not None:
        return None, reason
    f = memo_file(snap.args, snap.cwd)
    assert f is not None
    runs_dir = Path(str(sweep["runs_dir"])).resolve()
    config_dirs = [str(Path(d).resolve()) for d in sweep["config_dirs"]]
    parts = key(snap, config_dirs)
    if parts["code"] != snap.extra.get("code") or parts["configs"] != sweep.get("configs"):
        return None, "a code or config file changed during the run"
    keys = _cache_keys(runs_dir, snap.started_ns - MARGIN_NS, len(outcomes))
    if not keys:
        return None, "the jobs' result-cache manifests were not found"
    artifacts = _local_dir(SWEEP_END["artifacts"])
    assert artifacts is not None
    paths, listings = _store_paths(runs_dir, str(sweep["uri"]), artifacts, keys)
    summary: list[str] = []
    for o in sorted(outcomes, key=lambda o: _job_order(str(o.get("job_dir")))):
        summary += _job_summary_lines(Path(str(o["job_dir"])))
    summary += list(SWEEP_END.get("lines") or [])
    doc = {"format": FORMAT, "args": snap.args, "cwd": snap.cwd, "config_dirs": config_dirs, "key": parts,
           "paths": paths, "listings": listings, "outputs": outputs_state(paths, listings), "summary": summary,
           "written": time.time(), "jobs": len(outcomes)}
    f.parent.mkdir(parents=True, exist_ok=True)
    tmp = f.with_name(f".{f.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc))
    os.replace(tmp, f)
    return f, "written"
