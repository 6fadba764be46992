"""What a batch scheduler (SLURM, through submitit or ``sbatch``) tells a job about itself.

:func:`batch_job_tags` are the tags a job's case run carries when it runs as a SLURM job: the
job id as ``squeue``/``sacct`` show it (``<array job>_<task>`` for a task of a job array, which
is how ``hydra/launcher=submitit_slurm`` submits a sweep), the node, the partition and, under
submitit, the paths of the job's log files (what to open when a job failed).

:func:`cancel_submitit_jobs` is what a submitit sweep does when it is interrupted (Ctrl-C,
SIGTERM, a failing job): its SLURM jobs are cancelled and its local jobs terminated, as the
joblib and basic launchers' workers die with their sweep.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

__all__ = ["batch_job_tags", "slurm_job_id", "under_submitit", "submitit_folder", "cancel_submitit_jobs"]


def slurm_job_id(env: Mapping[str, str] | None = None) -> str | None:
    """The job's id as SLURM shows it (``1234`` or ``1234_5`` in an array), or None outside SLURM."""
    env = os.environ if env is None else env
    if "SLURM_JOB_ID" not in env:
        return None
    if env.get("SLURM_ARRAY_JOB_ID") and env.get("SLURM_ARRAY_TASK_ID"):
        return f"{env['SLURM_ARRAY_JOB_ID']}_{env['SLURM_ARRAY_TASK_ID']}"
    return env["SLURM_JOB_ID"]


def under_submitit(env: Mapping[str, str] | None = None) -> bool:
    """True in a job that submitit started (its local executor or SLURM)."""
    env = os.environ if env is None else env
    return bool(env.get("SUBMITIT_FOLDER")) and bool(env.get("SUBMITIT_EXECUTOR"))


def batch_job_tags(env: Mapping[str, str] | None = None) -> dict[str, str]:
    """``slurm.*`` tags of the current SLURM job (empty outside SLURM).

    Parameters
    ----------
    env : mapping, optional
        The environment (default: ``os.environ``).
    """
    env = os.environ if env is None else env
    jid = slurm_job_id(env)
    if jid is None:
        return {}
    tags = {"slurm.job_id": jid}
    for key, name in (("SLURM_JOB_ID", "slurm.raw_job_id"), ("SLURMD_NODENAME", "slurm.node"),
                      ("SLURM_JOB_PARTITION", "slurm.partition"), ("SLURM_CLUSTER_NAME", "slurm.cluster")):
        if env.get(key):
            tags[name] = env[key]
    if under_submitit(env):
        try:
            from submitit import JobEnvironment

            paths = JobEnvironment().paths
            tags["slurm.log"] = str(paths.stdout)
            tags["slurm.log_stderr"] = str(paths.stderr)
        except Exception:  # pragma: no cover - submitit missing or not its job after all
            pass
    return tags


def submitit_folder(raw: str | None, sweep_dir: str | os.PathLike) -> Path:
    """The folder of a submitit sweep's jobs: ``hydra.launcher.submitit_folder`` (resolved) up to
    its ``%j``, relative to ``sweep_dir``'s parent's working directory when relative; default
    ``<sweep_dir>/.submitit``."""
    if not raw:
        return Path(sweep_dir) / ".submitit"
    p = Path(str(raw).split("%j")[0].rstrip("/"))
    return p if p.is_absolute() else Path.cwd() / p


def cancel_submitit_jobs(executor: str, folder: os.PathLike | str) -> list[str]:
    """Cancel the jobs a submitit sweep started (its folder names them); what was cancelled.

    ``slurm``: ``scancel`` of every job id under ``folder`` (an array is cancelled whole; ids of
    jobs already finished are ignored by SLURM). ``local``: SIGTERM to each live submitit
    controller (``submitit.local._local``) whose id (its PID) names a folder there; it forwards
    the signal to its tasks, which close their MLflow runs KILLED and exit.

    Parameters
    ----------
    executor : str
        ``slurm`` or ``local``.
    folder : path-like
        The sweep's submitit folder.
    """
    import re
    import shutil
    import signal
    import subprocess

    folder = Path(folder)
    if not folder.is_dir():
        return []
    names = [p.name for p in folder.iterdir() if p.is_dir() and re.fullmatch(r"\d+(_\d+)?", p.name)]
    if executor == "slurm":
        ids = sorted({n.split("_")[0] for n in names}, key=int)
        if ids and shutil.which("scancel"):
            subprocess.run(["scancel", *ids], capture_output=True, timeout=120)
        return ids
    done = []
    for n in names:
        if "_" in n:
            continue
        try:
            cmd = Path(f"/proc/{n}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"submitit.local._local" in cmd and any(str(folder).encode() in c for c in cmd):
            try:
                os.kill(int(n), signal.SIGTERM)
                done.append(n)
            except OSError:
                pass
    return done
