"""Process hygiene of submitit sweeps: their jobs die with the sweep (SIGTERM, Ctrl-C).

The local executor needs no cluster (default tier); the SLURM one runs in the cluster tier on
the one-node cluster of ``tools/slurm-local.sh``.
"""

from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import pytest
from conftest import READY_BUDGET, default_sigint, wait_until
from helpers import TBEXP

pytestmark = pytest.mark.integration

#: jobs long enough to be interrupted in the middle (a few hundred 600 s records)
HEAVY = ["-m", "case=case1,case2", "repeats=200", "case.angles_deg=[3.3]", "source.duration=600",
         "figures.enabled=false", "progress=false"]


def _procs_naming(text: str) -> list[str]:
    """Live processes whose command line names ``text`` (zombies excluded)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmd and state != "Z":
            out.append(f"{d.name} {cmd}")
    return out


def _interrupt_sweep(launcher: list[str], tmp_path: Path, sig: int, env: dict | None = None) -> int:
    """Start the sweep, wait until its jobs compute, send ``sig`` to the sweep process only; its code."""
    sweep_dir = tmp_path / "sweep"
    e = dict(os.environ)
    e.pop("MLFLOW_TRACKING_URI", None)
    e.update(env or {})
    cmd = [*TBEXP, *HEAVY, *launcher, f"runs_dir={tmp_path / 'runs'}",
           "tracking.experiment=hygiene", f"hydra.sweep.dir={sweep_dir}"]
    with open(tmp_path / "sweep.log", "w") as log:
        proc = subprocess.Popen(cmd, cwd=tmp_path, env=e, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True, preexec_fn=default_sigint)
    try:
        # both jobs started and at least one test computed
        wait_until(lambda: len(_procs_naming("submitit.core._submit")) and len(
            [p for p in _procs_naming(str(sweep_dir)) if "submitit.core._submit" in p]) >= 2
            and any((tmp_path / "runs" / "cache").rglob("result.json")), budget=READY_BUDGET, poll=0.2)
        assert proc.poll() is None, (tmp_path / "sweep.log").read_text()[-3000:]
        os.kill(proc.pid, sig)
        return proc.wait(timeout=READY_BUDGET)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "ctrl-c"])
def test_submitit_local_jobs_die_with_their_sweep(sig, tmp_path):
    code = _interrupt_sweep(["hydra/launcher=submitit_local", "hydra.launcher.timeout_min=30"], tmp_path, sig)
    assert code != 0
    left = []

    def gone():
        left[:] = _procs_naming(str(tmp_path / "sweep"))
        return not left

    try:
        wait_until(gone, budget=120, poll=0.5)
    except TimeoutError:
        pytest.fail(f"still running after the sweep ended: {left}")
    assert "stopped local" in (tmp_path / "sweep.log").read_text()
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'runs' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("hygiene")
    statuses = [r.info.status for r in client.search_runs([exp.experiment_id])]
    assert statuses and "RUNNING" not in statuses  # the jobs closed their case runs KILLED


@pytest.mark.cluster
def test_slurm_jobs_are_cancelled_with_their_sweep(tmp_path_factory, tmp_path):
    from cluster_services import cluster_unavailable, slurm_cluster

    reason = cluster_unavailable()
    if reason:
        pytest.skip(reason)
    d = tmp_path_factory.mktemp("hygiene-slurm")
    with slurm_cluster(d / "slurm") as slurm_env:
        code = _interrupt_sweep(["hydra/launcher=submitit_slurm", "hydra.launcher.partition=debug"], tmp_path,
                                signal.SIGTERM, slurm_env)
        assert code != 0
        env = dict(os.environ, **slurm_env)

        def empty():
            out = subprocess.run(["squeue", "-h"], env=env, capture_output=True, text=True)
            return out.returncode == 0 and not out.stdout.strip()

        wait_until(empty, budget=READY_BUDGET, poll=0.5)
        assert not _procs_naming(str(tmp_path / "sweep"))
        assert "cancelled SLURM" in (tmp_path / "sweep.log").read_text()
