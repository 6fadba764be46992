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

import hashlib
import json
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["RERUN_ENV", "FORMAT", "Snapshot", "SWEEP_END", "memo_file", "guess_runs_dir", "key", "lookup",
           "forget", "record", "outputs_state", "hit_text", "rerun_mode"]

#: ``TBEXP_RERUN=full``: always the normal path (compose, check every test, log what is missing)
RERUN_ENV = "TBEXP_RERUN"
FORMAT = 1
MEMO_DIR = "memo"

#: environment variables whose values enter the key (by prefix, and by name), besides every
#: variable a config file on the search path reads with ``${oc.env:NAME}``
ENV_PREFIXES = ("TBEXP_", "MLFLOW_", "HYDRA_", "PYTHON", "NUMBA_", "OMP_", "MKL_", "OPENBLAS_", "JOBLIB_",
                "LOKY_", "MPL", "SQLALCHEMY_")
ENV_NAMES = ("USER", "LOGNAME", "HOME", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "TMPDIR", "VIRTUAL_ENV")
#: how the run reports, not what it does (``--debug`` is dropped from the command line for the same reason)
ENV_IGNORED = (RERUN_ENV, "TBEXP_DEBUG")

#: launchers whose jobs are the sweep's jobs, run once each, nothing else (a rerun does the same)
LAUNCHERS = ("hydra._internal.core_plugins.basic_launcher.BasicLauncher",
             "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher")
SWEEPERS = ("hydra._internal.core_plugins.basic_sweeper.BasicSweeper",)
#: resolvers whose value depends only on the config and the environment
RESOLVERS = {"oc.env", "env", "oc.select", "oc.decode", "oc.create", "oc.deprecated", "oc.dict.keys",
             "oc.dict.values", "tbexp.runs_dir", "hydra"}
#: a file of the code or configs changed less than this before the run started (or during it): no memo
MARGIN_NS = 2_000_000_000

#: filled by the sweep's tracking callback when the sweep summary was logged (the launching process)
SWEEP_END: dict[str, Any] = {}

_ENV_REF = re.compile(r"\$\{\s*(?:oc\.env|env)\s*:\s*([A-Za-z_][A-Za-z0-9_]*)")
_RESOLVER = re.compile(r"\$\{\s*([A-Za-z_][\w.]*)\s*:")


def rerun_mode(env: Mapping[str, str] | None = None) -> str:
    """``"memo"`` (the default) or ``"full"`` from ``TBEXP_RERUN``; another value is a ``ValueError``."""
    value = (os.environ if env is None else env).get(RERUN_ENV, "").strip().lower()
    if value in ("", "auto", "memo"):
        return "memo"
    if value == "full":
        return "full"
    raise ValueError(f"{RERUN_ENV}={value!r}: expected 'full' (always the normal path) or unset")


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:32]


@dataclass
class Snapshot:
    """What the command started with: its arguments, folder, environment, ``sys.path`` and time."""

    args: list[str]
    cwd: str
    env: dict[str, str]
    sys_path: list[str]
    started_ns: int
    executable: str = sys.executable
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def take(cls, args: Sequence[str]) -> "Snapshot":
        """The snapshot of this process now (``--debug`` dropped from ``args``)."""
        return cls(args=[a for a in args if a != "--debug"], cwd=os.getcwd(), env=dict(os.environ),
                   sys_path=list(sys.path), started_ns=time.time_ns())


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


# --- the key ----------------------------------------------------------------------------------
def _stat(p: Path | str, *, ctime: bool = False) -> list[int] | None:
    try:
        st = os.stat(p)
    except OSError:
        return None
    out = [st.st_ino, st.st_size, st.st_mtime_ns]
    return out + [st.st_ctime_ns] if ctime else out


def _files(root: Path) -> Iterable[tuple[str, Path]]:
    """Every file below ``root`` (symlinks followed, no bytecode, no hidden folders), sorted."""
    if root.is_file():
        yield root.name, root
        return
    for d, dirs, files in os.walk(root, followlinks=True):
        dirs[:] = sorted(x for x in dirs if x != "__pycache__" and not x.startswith("."))
        for f in sorted(files):
            if not f.endswith((".pyc", ".pyo")):
                p = Path(d) / f
                yield str(p.relative_to(root)), p


class _Tree:
    """Content (and optionally stat) digest of file trees, and their newest change time."""

    def __init__(self, with_stat: bool) -> None:
        self.h = hashlib.sha256()
        self.with_stat = with_stat
        self.newest_ns = 0
        self.count = 0

    def add(self, root: Path) -> None:
        self.h.update(f"\0root {root}\0".encode())
        if not root.exists():
            self.h.update(b"missing")
            return
        for rel, p in _files(root):
            st = os.stat(p)
            self.newest_ns = max(self.newest_ns, st.st_ctime_ns, st.st_mtime_ns)
            self.h.update(f"\0{rel}\0".encode())
            if self.with_stat:
                self.h.update(f"{st.st_size} {st.st_mtime_ns}\0".encode())
            self.h.update(p.read_bytes())
            self.count += 1

    def digest(self) -> str:
        return self.h.hexdigest()[:32]


def _config_texts(dirs: Sequence[str]) -> Iterable[str]:
    for d in dirs:
        root = Path(d)
        if root.exists():
            for _, p in _files(root):
                if p.suffix in (".yaml", ".yml"):
                    yield p.read_text(errors="replace")


def env_names(env: Mapping[str, str], config_dirs: Sequence[str], args: Sequence[str]) -> list[str]:
    """The environment variables the key covers (see :data:`ENV_PREFIXES`); sorted."""
    names = {k for k in env if k.startswith(ENV_PREFIXES) or k in ENV_NAMES}
    for text in [*_config_texts(config_dirs), *args]:
        names.update(_ENV_REF.findall(text))
    return sorted(names - set(ENV_IGNORED))


def _dist_infos(sys_path: Sequence[str]) -> list:
    """The installed distributions (and ``.pth`` / editable finders) on ``sys.path``, with their stat."""
    out = []
    for entry in sys_path:
        d = Path(entry or ".")
        if not d.is_dir():
            out.append([entry, _stat(d)])
            continue
        out.append([entry, _stat(d)])
        try:
            names = sorted(os.listdir(d))
        except OSError:
            continue
        for n in names:
            if n.endswith((".dist-info", ".egg-info", ".pth", ".egg-link")) or n.startswith("__editable__"):
                out.append([n, _stat(d / n, ctime=True)])
    return out


def _entry_points(sys_path: Sequence[str]) -> list[tuple[str, str, str]]:
    """``(group, name, value)`` of every ``tbexp.*`` entry point on ``sys.path`` (read, never imported)."""
    out = []
    for entry in sys_path:
        d = Path(entry or ".")
        if not d.is_dir():
            continue
        for info in sorted(d.glob("*.dist-info")) + sorted(d.glob("*.egg-info")):
            f = info / "entry_points.txt"
            try:
                text = f.read_text()
            except OSError:
                continue
            group = ""
            for line in text.splitlines():
                line = line.strip()
                if line.startswith("[") and line.endswith("]"):
                    group = line[1:-1].strip()
                elif "=" in line and group.startswith("tbexp"):
                    name, value = (s.strip() for s in line.split("=", 1))
                    out.append((group, name, value))
    return sorted(set(out))


def _module_roots(modules: Iterable[str]) -> list[Path]:
    """The folders (or files) of the top-level packages of ``modules`` (found, not imported)."""
    import importlib.util

    roots: set[Path] = set()
    for mod in modules:
        top = mod.split(".")[0]
        try:
            spec = importlib.util.find_spec(top)
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            roots.add(Path(f"<missing module {top}>"))
            continue
        if spec.submodule_search_locations:
            roots.update(Path(p).resolve() for p in spec.submodule_search_locations)
        elif spec.origin:
            roots.add(Path(spec.origin).resolve())
    return sorted(roots)


def code_roots(sys_path: Sequence[str]) -> list[Path]:
    """tbexp, the packages of every ``tbexp.*`` plugin and every ``hydra_plugins`` folder."""
    tbexp_root = Path(__file__).resolve().parents[1]
    modules = {value.split(":")[0] for _, _, value in _entry_points(sys_path)}
    modules.add("hydra_plugins")
    roots = {tbexp_root, *_module_roots(m for m in modules if m.split(".")[0] != "tbexp")}
    return sorted(roots)


def key(snap: Snapshot, config_dirs: Sequence[str]) -> tuple[dict[str, str], int]:
    """Everything a rerun of the same command depends on, as ``({part: hash}, newest change in ns)``.

    Parts: ``command`` (arguments, folder), ``python`` (interpreter, ``sys.path``), ``env``
    (the variables of :func:`env_names` and their values), ``configs`` (the content of every
    file in the config search path's folders), ``code`` (content, size and mtime of every
    file of tbexp, its plugins' packages and ``hydra_plugins``; the ``tbexp.*`` entry points),
    ``stack`` (every installed distribution: name, version, and the stat of its metadata).

    Parameters
    ----------
    snap : Snapshot
        The command.
    config_dirs : sequence of str
        The folders of the config search path (``file`` and resolved ``pkg`` sources).
    """
    names = env_names(snap.env, config_dirs, snap.args)
    configs = _Tree(with_stat=False)
    for d in config_dirs:
        configs.add(Path(d))
    code = _Tree(with_stat=True)
    for r in code_roots(snap.sys_path):
        code.add(r)
    parts = {
        "command": _sha([snap.args, snap.cwd]),
        "python": _sha([snap.executable, sys.version, sys.prefix, snap.sys_path]),
        "env": _sha([[n, snap.env.get(n)] for n in names]),
        "configs": configs.digest(),
        "code": _sha([code.digest(), _entry_points(snap.sys_path)]),
        "stack": _sha(_dist_infos(snap.sys_path)),
    }
    return parts, max(configs.newest_ns, code.newest_ns)


# --- the stores after the run -----------------------------------------------------------------
def _listing(d: Path) -> list:
    try:
        names = sorted(os.listdir(d))
    except OSError:
        return [str(d), None]
    return [str(d), _stat(d), [[n, _stat(d / n)] for n in names]]


def outputs_state(paths: Sequence[str], listings: Sequence[str]) -> str:
    """Hash of the stat of ``paths`` and of the folders ``listings`` with the stat of each entry.

    Parameters
    ----------
    paths : sequence of str
        Files and folders (a missing one counts as missing).
    listings : sequence of str
        Folders whose entries are listed (an added or removed entry changes the hash).
    """
    return _sha([[[p, _stat(p)] for p in paths], [_listing(Path(d)) for d in listings]])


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
        parts, _ = key(snap, doc["config_dirs"])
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
        try:
            f.unlink()
        except OSError:
            pass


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


def why_not(sweep: Mapping[str, Any], outcomes: Sequence[Mapping[str, Any]], snap: Snapshot) -> str | None:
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
    parts, newest = key(snap, config_dirs)
    if newest >= snap.started_ns - MARGIN_NS:
        return None, "a config or code file changed just before or during the run"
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
