"""The multirun's side of the rerun memo (:mod:`tbexp.experiment.cache.memo`): what its config says, writing it."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

__all__ = ["memo_info", "write_memo", "source_name", "job_store"]


def source_name(cfg: Any) -> str | None:
    """``source.name`` of a job's config (the memo is written for simulated sources only)."""
    try:
        return str(cfg.source.name)
    except Exception:  # noqa: BLE001 - a config without a source: the job reports it
        return None


def _config_dirs(sources: Any) -> list[str] | None:
    """The folders of Hydra's config search path (``None`` if one cannot be located)."""
    import importlib.util

    out = []
    for src in sources or []:
        schema, path = str(src.get("schema")), str(src.get("path") or "")
        if schema == "structured":
            continue  # configs stored from code: covered by the code and the installed packages
        if schema == "file":
            out.append(path)
        elif schema == "pkg":
            spec = importlib.util.find_spec(path)
            if spec is None or not spec.submodule_search_locations:
                return None
            out += [str(p) for p in spec.submodule_search_locations]
        else:
            return None
    return out


def job_store(c: Any) -> dict:
    """Where a job's results went (its ``runs_dir`` and tracking store): the memo covers one of each."""
    try:
        from ..experiment.run.study import resolve_runs_dir
        from ..tracking._mlflow import resolve_tracking_uri

        rd = resolve_runs_dir(c)
        t = c.get("tracking") or {}
        return {"runs_dir": str(rd), "store": resolve_tracking_uri(t, rd) if t.get("enabled", True) else None}
    except Exception:  # noqa: BLE001 - then the memo is not written
        return {}


def memo_info(config: Any, jobs: int | None) -> dict:
    """What the rerun memo (:mod:`tbexp.experiment.cache.memo`) needs to know of the multirun's config."""
    try:
        hc = config.hydra
        unresolved = OmegaConf.to_container(config, resolve=False)
        if not isinstance(unresolved, dict):
            raise TypeError(f"the multirun's config is not a mapping: {type(unresolved).__name__}")
        unresolved.pop("hydra", None)
        for part in ("sweeper", "launcher", "job"):
            unresolved[f"hydra.{part}"] = OmegaConf.to_container(hc[part], resolve=False)
        rd = config.get("runs_dir")
        runs_dir = Path(str(rd)).expanduser().resolve() if rd else (Path(str(hc.runtime.cwd)) / "runs").resolve()
        dirs = _config_dirs(hc.runtime.config_sources)
        dirs = None if dirs is None else [str(Path(d).resolve()) for d in dirs]
        from ..experiment.cache.memo import configs_digest

        configs = configs_digest(dirs) if dirs is not None else None  # the memo is written if unchanged at the end
        return {"sweeper": str(OmegaConf.select(hc, "sweeper._target_", default="")),
                "launcher": str(OmegaConf.select(hc, "launcher._target_", default="")),
                "verbose": bool(hc.verbose), "force": bool(config.get("force", False)), "unresolved": unresolved,
                "tracking_enabled": bool(OmegaConf.select(config, "tracking.enabled", default=False)),
                "runs_dir": str(runs_dir), "config_dirs": dirs, "configs": configs, "jobs": jobs,
                "ok": dirs is not None}
    except Exception as exc:  # noqa: BLE001 - no memo then
        return {"ok": False, "error": f"{type(exc).__name__}: {exc}"}


def write_memo(snap: Any, info: dict | None, outcomes: list[dict], debug: bool) -> None:
    """After a multirun: the rerun memo if every condition holds, else remove any (never fails the run)."""
    from ..experiment.cache import memo

    info = dict(info or {})
    try:
        if not info.get("ok"):
            f, why = None, "the config search path or the sweep's config could not be read " + info.get("error", "")
        else:
            info["uri"] = memo.SWEEP_END.get("uri")
            f, why = memo.record(snap, info, outcomes)
    except Exception as exc:  # noqa: BLE001 - the memo is an optimisation only
        f, why = None, f"{type(exc).__name__}: {exc}"
    if f is None:
        memo.forget(snap)
    if debug:
        print(f"tbexp: rerun memo {'written to ' + str(f) if f else 'not written: ' + why}", file=sys.stderr)
