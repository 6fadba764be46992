"""Helpers shared by the framework tests: composing the real Hydra config, running `tbexp` in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from tbexp.experiment.config.schema import register_schemas
from tbexp.model.cases import conf_dir

SMALL = [
    "repeats=2",
    "source.duration=40",
    "figures.curve_points=3",
    "progress=false",
]


def compose_cfg(overrides=(), *, runs_dir: Path | None = None, config_dir: Path | None = None):
    """The composed, schema-validated config (what the `tbexp` app receives)."""
    register_schemas()
    GlobalHydra.instance().clear()
    ov = list(overrides)
    if runs_dir is not None:
        ov.append(f"runs_dir={runs_dir}")
    with initialize_config_dir(config_dir=str(config_dir or conf_dir()), version_base=None):
        return compose(config_name="config", overrides=ov)


def subprocess_env(**extra) -> dict:
    """The environment for a `tbexp` subprocess: no MLFLOW_TRACKING_URI from outside, plus ``extra``."""
    env = dict(os.environ)
    env.pop("MLFLOW_TRACKING_URI", None)
    env.update(extra)
    return env


#: the `tbexp` command as a subprocess runs it (this interpreter, the package on its path)
TBEXP = [sys.executable, "-m", "tbexp.cli"]


def run_tbexp(*args: str, cwd: Path, env: Mapping[str, str] | None = None, timeout: float = 600,
              check: bool = False) -> subprocess.CompletedProcess:
    """Run ``tbexp ARGS`` (``python -m tbexp.cli``) in ``cwd``, its output captured as text.

    The environment is :func:`subprocess_env` (no ``MLFLOW_TRACKING_URI``, and no
    ``HYDRA_FULL_ERROR``, from outside: the messages are the user's) plus ``env``; with
    ``check`` the exit status must be 0 (else the tails of stdout and stderr are the message).
    """
    e = subprocess_env()
    e.pop("HYDRA_FULL_ERROR", None)
    e.update(env or {})
    out = subprocess.run([*TBEXP, *args], cwd=cwd, env=e, capture_output=True, text=True, timeout=timeout)
    if check:
        assert out.returncode == 0, (out.stdout[-2000:], out.stderr[-4000:])
    return out


def cached_count(runs: Path) -> int:
    """How many tests the result cache under ``runs`` holds."""
    return len(list((runs / "cache" / "tests").glob("*/*/result.json")))


#: A user's own case: a bauble on a 1.715 m string, the base case plus its deltas.
USER_CASE = """\
# a bauble on a 1.715 m string: no barrier, no magnets
defaults: [_base, _self_]
name: mine
omega0: 2.391
length: 1.715
angles_deg: [9.3]
"""


def interrupt_after_first_result(cmd: list[str], cwd: Path, runs: Path):
    """Run ``cmd`` in its own process group, send the group SIGINT (a terminal's Ctrl-C) once the
    first test result is stored under ``runs``, and wait for it (600 s budgets).

    Returns ``(proc, stderr)``. The group is killed if the command is still running when this
    returns or fails; processes it left behind after exiting are for the caller to check.
    """
    import signal
    import subprocess
    import time

    from conftest import default_sigint

    proc = subprocess.Popen(cmd, cwd=cwd, env=subprocess_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True, preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 600
        while not cached_count(runs):
            assert proc.poll() is None, proc.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    return proc, err


def real_clips_dir():
    """The real clips with reference tracks: ``$TBEXP_REAL_CLIPS``, else ``../shared/real-clips``
    beside the checkout (where CI puts its copy), else ``/work/shared/real-clips``; ``None`` if none is there."""
    import os
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    for p in (os.environ.get("TBEXP_REAL_CLIPS"), root.parent / "shared" / "real-clips", "/work/shared/real-clips"):
        if p and Path(p).is_dir():
            return Path(p)
    return None
