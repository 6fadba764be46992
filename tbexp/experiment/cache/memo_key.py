"""The rerun memo's key: what a rerun of the same command depends on, and the state of the stores.

Standard library only: :mod:`tbexp.experiment.cache.memo` computes it before anything heavy is imported.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["RERUN_ENV", "ENV_PREFIXES", "ENV_NAMES", "ENV_IGNORED", "Snapshot", "env_names", "code_roots",
           "configs_digest", "code_digest", "package_roots", "key", "outputs_state"]

#: ``TBEXP_RERUN=full``: always the normal path (compose, check every test, log what is missing)
RERUN_ENV = "TBEXP_RERUN"

#: environment variables whose values enter the key (by prefix, and by name), besides every
#: variable a config file on the search path reads with ``${oc.env:NAME}``
ENV_PREFIXES = ("TBEXP_", "MLFLOW_", "HYDRA_", "PYTHON", "NUMBA_", "OMP_", "MKL_", "OPENBLAS_", "JOBLIB_",
                "LOKY_", "MPL", "SQLALCHEMY_")
ENV_NAMES = ("USER", "LOGNAME", "HOME", "XDG_CACHE_HOME", "XDG_CONFIG_HOME", "TMPDIR", "VIRTUAL_ENV")
#: how the run reports, not what it does (``--debug`` is dropped from the command line for the same reason)
ENV_IGNORED = (RERUN_ENV, "TBEXP_DEBUG")

_ENV_REF = re.compile(r"\$\{\s*(?:oc\.env|env)\s*:\s*([A-Za-z_][A-Za-z0-9_]*)")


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
    def take(cls, args: Sequence[str]) -> Snapshot:
        """The snapshot of this process now (``--debug`` dropped from ``args``)."""
        return cls(args=[a for a in args if a != "--debug"], cwd=os.getcwd(), env=dict(os.environ),
                   sys_path=list(sys.path), started_ns=time.time_ns())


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
    """Digest of file trees: names, contents and stat (inode, size, mtime, ctime) of every file."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def add(self, root: Path) -> None:
        self.h.update(f"\0root {root}\0".encode())
        if not root.exists():
            self.h.update(b"missing")
            return
        for rel, p in _files(root):
            st = os.stat(p)
            self.h.update(f"\0{rel}\0{st.st_ino} {st.st_size} {st.st_mtime_ns} {st.st_ctime_ns}\0".encode())
            self.h.update(p.read_bytes())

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


def package_roots(modules: Iterable[str], *, mark_missing: bool = False) -> set[Path]:
    """The folders (or single files) of the top-level packages of ``modules`` (found, not imported).

    Parameters
    ----------
    modules : iterable of str
        Dotted module names; only their top-level packages count.
    mark_missing : bool, default False
        Keep a marker path for a package that cannot be found, and its search locations even
        when they do not exist (a digest then changes when the package appears); otherwise
        only the existing folders and files.
    """
    import importlib.util

    roots: set[Path] = set()
    for mod in modules:
        top = mod.split(".")[0]
        try:
            spec = importlib.util.find_spec(top)
        except (ImportError, ValueError):
            spec = None
        if spec is None:
            if mark_missing:
                roots.add(Path(f"<missing module {top}>"))
            continue
        if spec.submodule_search_locations:
            roots.update(Path(p).resolve() for p in spec.submodule_search_locations if mark_missing or os.path.isdir(p))
        elif spec.origin and (mark_missing or os.path.isfile(spec.origin)):
            roots.add(Path(spec.origin).resolve())
    return roots


def code_roots(sys_path: Sequence[str]) -> list[Path]:
    """tbexp, the packages of every ``tbexp.*`` plugin and every ``hydra_plugins`` folder."""
    tbexp_root = Path(__file__).resolve().parents[2]
    modules = {value.split(":")[0] for _, _, value in _entry_points(sys_path)}
    modules.add("hydra_plugins")
    roots = {tbexp_root, *package_roots((m for m in modules if m.split(".")[0] != "tbexp"), mark_missing=True)}
    return sorted(roots)


def configs_digest(config_dirs: Sequence[str]) -> str:
    """Digest of every file in the folders of the config search path (names, contents, stat).

    Parameters
    ----------
    config_dirs : sequence of str
        The folders (``file`` sources and resolved ``pkg`` sources).
    """
    tree = _Tree()
    for d in config_dirs:
        tree.add(Path(d))
    return tree.digest()


def code_digest(sys_path: Sequence[str]) -> str:
    """Digest of the files of :func:`code_roots` (names, contents, stat) and the ``tbexp.*`` entry points.

    Parameters
    ----------
    sys_path : sequence of str
        Where to look for installed plugins.
    """
    tree = _Tree()
    for r in code_roots(sys_path):
        tree.add(r)
    return _sha([tree.digest(), _entry_points(sys_path)])


def key(snap: Snapshot, config_dirs: Sequence[str]) -> dict[str, str]:
    """Everything a rerun of the same command depends on, as ``{part: hash}``.

    Parts: ``command`` (arguments, folder), ``python`` (interpreter, ``sys.path``), ``env``
    (the variables of :func:`env_names` and their values), ``configs``
    (:func:`configs_digest`), ``code`` (:func:`code_digest`: tbexp, its plugins' packages,
    ``hydra_plugins``, the ``tbexp.*`` entry points), ``stack`` (every installed
    distribution: name, version, and the stat of its metadata).

    Parameters
    ----------
    snap : Snapshot
        The command.
    config_dirs : sequence of str
        The folders of the config search path (``file`` and resolved ``pkg`` sources).
    """
    names = env_names(snap.env, config_dirs, snap.args)
    return {
        "command": _sha([snap.args, snap.cwd]),
        "python": _sha([snap.executable, sys.version, sys.prefix, snap.sys_path]),
        "env": _sha([[n, snap.env.get(n)] for n in names]),
        "configs": configs_digest(config_dirs),
        "code": code_digest(snap.sys_path),
        "stack": _sha(_dist_infos(snap.sys_path)),
    }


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
