"""What a job reads from Hydra's runtime: its overrides, folder, number and sweep (``{}``/``None`` outside Hydra)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["multirun", "job_overrides", "hydra_job_num", "hydra_job_dir", "sweep_dir"]


def _hc():
    from hydra.core.hydra_config import HydraConfig

    return HydraConfig.get() if HydraConfig.initialized() else None


def multirun() -> bool:
    """Whether this job is part of a Hydra multirun."""
    try:
        hc = _hc()
        return hc is not None and str(hc.mode) == "RunMode.MULTIRUN"
    except Exception:  # pragma: no cover
        return False


def job_overrides() -> list[str]:
    """This job's command-line overrides (its coordinates in a sweep)."""
    try:
        hc = _hc()
        return [str(o) for o in hc.overrides.task] if hc is not None else []
    except Exception:  # pragma: no cover
        return []


def hydra_job_num() -> int:
    """This job's number in its sweep (0 outside a multirun)."""
    try:
        hc = _hc()
        return int(hc.job.num) if hc is not None else 0
    except Exception:  # pragma: no cover
        return 0


def hydra_job_dir() -> Path | None:
    """This Hydra job's output folder (None outside Hydra)."""
    try:
        hc = _hc()
        return Path(hc.runtime.output_dir) if hc is not None else None
    except Exception:  # pragma: no cover
        return None


def sweep_dir() -> Path | None:
    """The multirun's sweep folder (absolute), None outside a multirun."""
    if not multirun():
        return None
    hc = _hc()
    d = Path(hc.sweep.dir)
    return d if d.is_absolute() else Path(hc.runtime.cwd) / d
