"""What a batch scheduler (SLURM, through submitit or ``sbatch``) tells a job about itself.

:func:`batch_job_tags` are the tags a job's case run carries when it runs as a SLURM job: the
job id as ``squeue``/``sacct`` show it (``<array job>_<task>`` for a task of a job array, which
is how ``hydra/launcher=submitit_slurm`` submits a sweep), the node, the partition and, under
submitit, the paths of the job's log files (what to open when a job failed).
"""

from __future__ import annotations

import os
from typing import Mapping

__all__ = ["batch_job_tags", "slurm_job_id", "under_submitit"]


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
