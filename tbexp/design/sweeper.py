"""An Optuna sweeper for Hydra on current Optuna, with a resumable, shared RDB study.

Why not ``hydra-optuna-sweeper``: its last release (1.3.0) requires ``optuna<3``, whose
RDB storage does not work with SQLAlchemy 2 (MLflow 3's requirement): creating a SQLite
study fails in ``get_current_version`` (checked in this project's environment). This
sweeper keeps its config shape (``hydra/sweeper=tbexp_optuna``, ``hydra.sweeper.n_trials``,
``hydra.sweeper.params`` with ``interval()``, ``tag(log, interval())``, ``range()``,
``choice()``; ``direction``; ``sampler`` with ``_target_``) on Optuna 4/5.

Resumption and workers. The study lives in an RDB (default ``sqlite:///<runs>/optuna.db``);
``n_trials`` is the study's total. Each trial records its owner (host and pid of the
sweeper). At start, a RUNNING trial whose owner is dead (same host: the pid is gone; other
host: started more than ``stale_after`` seconds ago; a sweeper that ran as a SLURM job: that
job is no longer in ``squeue``) is marked FAIL (tag ``tbexp.stale``) and its parameters are
enqueued once, so a kill -9 or a ``scancel`` loses no trial and the rerun runs it again (its
tests come from the result cache); a running sweeper looks again every ``STALE_CHECK_S``
seconds, so the study goes on without the dead worker. Several sweepers (processes, submitit jobs, SLURM jobs on
several nodes with the study in PostgreSQL) may share the study: each counts the trials
finished or running in the storage before asking for more.

Storage: ``hydra.sweeper.storage``, else the environment's ``TBEXP_OPTUNA_STORAGE`` (one
setting for every worker of a cluster, like ``MLFLOW_TRACKING_URI``), else
``sqlite:///<runs_dir>/optuna.db``. Workers of a job array (``SLURM_ARRAY_TASK_ID``) offset the
sampler's seed by 1000 × their task id, so that workers that start together do not draw the
same random start-up designs; the offset by the trials already stored counts only those of
earlier sessions (not the sibling tasks'), so task 0 of a new array draws a lone worker's designs.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import os
import socket
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hydra.plugins.launcher import Launcher
from hydra.plugins.sweeper import Sweeper
from omegaconf import DictConfig

log = logging.getLogger("tbexp")

__all__ = ["OptunaSweeperImpl", "distribution_from_override", "stale_trials", "remaining_trials", "ask_lock"]

OWNER = "tbexp.owner"
SLURM_JOB = "tbexp.slurm_job"  # the SLURM job of the trial's sweeper (its owner on a cluster)
STORAGE_ENV = "TBEXP_OPTUNA_STORAGE"
STALE_CHECK_S = 30.0  # s between two looks for dead workers' trials during a sweep (one squeue per such trial)
STALE = "tbexp.stale"
RETRY_OF = "tbexp.retry_of"


def distribution_from_override(override) -> Any:
    """An Optuna distribution from a Hydra sweep override (the original plugin's grammar)."""
    from hydra.core.override_parser.types import IntervalSweep, Transformer
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    key = override.get_key_element()
    if not override.is_sweep_override():
        return override.get_value_element_as_str()
    value = override.value()
    if override.is_choice_sweep():
        return CategoricalDistribution(list(override.sweep_iterator(transformer=Transformer.encode)))
    if override.is_range_sweep():
        start, stop, step = value.start, value.stop, value.step
        if all(isinstance(x, int) for x in (start, stop, step)):
            return IntDistribution(int(start), int(stop) - 1, step=int(step))
        n = int(math.floor((stop - start) / step + 1e-9))
        return FloatDistribution(float(start), float(start + (n - 1) * step), step=float(step))
    if override.is_interval_sweep():
        assert isinstance(value, IntervalSweep)
        lo, hi = value.start, value.end
        if lo is None or hi is None or not lo < hi:
            raise ValueError(f"hydra.sweeper.params.{key}: interval needs start < end, got {lo}, {hi}")
        is_int = "int" in value.tags or (isinstance(lo, int) and isinstance(hi, int))
        if is_int:
            return IntDistribution(int(lo), int(hi), log="log" in value.tags)
        return FloatDistribution(float(lo), float(hi), log="log" in value.tags)
    raise ValueError(f"hydra.sweeper.params.{key}: unsupported sweep {override.input_line!r}")


def _owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    return True


def slurm_job_gone(job_id: str) -> bool | None:
    """Whether SLURM job ``job_id`` has left the queue (None: cannot tell, no ``squeue`` here)."""
    import shutil
    import subprocess

    if not shutil.which("squeue"):
        return None
    try:
        out = subprocess.run(["squeue", "-h", "-o", "%T", "-j", job_id], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return "Invalid job id" in out.stderr or None  # finished long ago; other errors: cannot tell
    return out.stdout.strip() in ("", "COMPLETED", "CANCELLED", "FAILED", "TIMEOUT", "NODE_FAIL", "PREEMPTED",
                                  "OUT_OF_MEMORY", "BOOT_FAIL", "DEADLINE")


def stale_trials(study, *, stale_after: float) -> list:
    """RUNNING trials whose sweeper is gone (see the module docstring)."""
    from optuna.trial import TrialState

    from tbexp.experiment.jobs.scheduler import slurm_job_id

    host = socket.gethostname()
    now = time.time()
    out = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = str(t.user_attrs.get(OWNER, ""))
        h, _, pid = owner.rpartition(":")
        job = t.user_attrs.get(SLURM_JOB)
        if job and str(job) != slurm_job_id():  # another SLURM job's trial: stale once that job is gone
            gone = slurm_job_gone(str(job))
            if gone is not None:
                if gone:
                    out.append(t)
                continue
        if h == host and pid.isdigit():
            if not _alive(int(pid)):
                out.append(t)
        elif t.datetime_start is not None and now - t.datetime_start.timestamp() > stale_after:
            out.append(t)
    return out


def requeue_stale(study, *, stale_after: float) -> int:
    """Mark dead owners' RUNNING trials FAIL and enqueue their parameters once; how many."""
    from optuna.trial import TrialState

    n = 0
    for t in stale_trials(study, stale_after=stale_after):
        try:
            study._storage.set_trial_user_attr(t._trial_id, STALE, True)
            ok = study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
        except Exception:  # another worker got there first (the trial is finished now)
            continue
        if ok:
            study.enqueue_trial(dict(t.params), user_attrs={RETRY_OF: t.number})
            n += 1
            log.warning("optuna: trial %d of a dead sweeper (%s) requeued", t.number, t.user_attrs.get(OWNER))
    return n


def remaining_trials(study, n_trials: int) -> int:
    """``n_trials`` minus the trials finished (not stale) or running in the storage."""
    from optuna.trial import TrialState

    used = 0
    for t in study.get_trials(deepcopy=False):
        counted = t.state in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING)
        if counted or (t.state == TrialState.FAIL and not t.user_attrs.get(STALE)):
            used += 1
    return n_trials - used


@contextlib.contextmanager
def ask_lock(url: str, study_name: str):
    """Hold the study's lock while a worker counts what is left and asks for its trials.

    Without it two workers of one study can both see one trial left and both ask for it: the
    study ends with more than ``n_trials``. The lock lives where the storage lives, so it spans
    every worker that shares the storage, and it goes with a worker that dies:

    - PostgreSQL: a session advisory lock (``pg_advisory_lock``) on a connection of its own;
    - MySQL: ``GET_LOCK``, likewise;
    - SQLite (one machine): an ``flock`` on ``<database>.ask.lock`` next to the file.

    Other storages: no lock (a worker may then overshoot by its batch).
    """
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url
    from sqlalchemy.pool import NullPool

    u = make_url(url)
    backend = u.get_backend_name()
    if backend == "sqlite":
        if not u.database or u.database == ":memory:":
            yield
            return
        import fcntl

        with open(f"{u.database}.ask.lock", "a+") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)
        return
    if backend not in ("postgresql", "mysql"):
        yield
        return
    key = int.from_bytes(hashlib.sha256(f"tbexp.ask:{study_name}".encode()).digest()[:8], "big", signed=True)
    engine = create_engine(u, poolclass=NullPool)  # closing the connection ends the session (and any lock)
    try:
        with engine.connect() as conn:
            args: dict[str, int | str]
            if backend == "postgresql":
                take, release, args = "SELECT pg_advisory_lock(:k)", "SELECT pg_advisory_unlock(:k)", {"k": key}
            else:
                take, release, args = "SELECT GET_LOCK(:k, -1)", "SELECT RELEASE_LOCK(:k)", {"k": f"tbexp.ask.{key}"}
            conn.execute(text(take), args)
            conn.commit()
            try:
                yield
            finally:
                conn.execute(text(release), args)
                conn.commit()
    finally:
        engine.dispose()


class OptunaSweeperImpl(Sweeper):
    """Hydra Sweeper (see the module docstring); instantiated by Hydra from its config."""

    def __init__(self, sampler: Any = None, direction: Any = "minimize", storage: str | None = None,
                 study_name: str | None = None, n_trials: int = 20, n_jobs: int = 1,
                 params: Mapping[str, str] | None = None, stale_after: float = 3600.0,
                 max_failure_rate: float = 0.0, top_k: int = 5, figures: bool = True) -> None:
        self.sampler_cfg = sampler
        self.direction = direction
        self.storage = storage
        self.study_name = study_name
        self.n_trials = int(n_trials)
        self.n_jobs = max(1, int(n_jobs))
        self.params = dict(params or {})
        self.stale_after = float(stale_after)
        self.max_failure_rate = float(max_failure_rate)
        self.top_k = int(top_k)
        self.figures = bool(figures)
        self.job_idx = 0
        self.config = None
        self.hydra_context = None
        self.launcher = None

    def setup(self, *, hydra_context, task_function, config) -> None:
        from hydra.core.plugins import Plugins

        self.config = config
        self.hydra_context = hydra_context
        self.launcher = Plugins.instance().instantiate_launcher(
            config=config, hydra_context=hydra_context, task_function=task_function
        )

    def _set_up(self) -> tuple[DictConfig, Launcher]:
        """The config and launcher :meth:`setup` was given (Hydra calls it before :meth:`sweep`)."""
        if self.config is None or self.launcher is None:
            raise RuntimeError("the optuna sweeper was not set up: Hydra calls setup() before sweep()")
        return self.config, self.launcher

    # --- configuration --------------------------------------------------------------------
    def _directions(self) -> list[str]:
        d = self.direction
        ds = [d] if isinstance(d, str) else [str(x) for x in d]
        for x in ds:
            if x not in ("minimize", "maximize"):
                raise ValueError(f"hydra.sweeper.direction: 'minimize' or 'maximize' (or a list), got {x!r}")
        return ds

    def _storage_url(self) -> str:
        if self.storage:
            return str(self.storage)
        if os.environ.get(STORAGE_ENV):
            return os.environ[STORAGE_ENV]
        from tbexp.experiment.run.study import resolve_runs_dir

        config, _ = self._set_up()
        rd = resolve_runs_dir({"runs_dir": config.get("runs_dir")})
        rd.mkdir(parents=True, exist_ok=True)
        return f"sqlite:///{rd / 'optuna.db'}"

    def _sampler(self, n_stored: int):
        """The sampler; on a resumed study its seed is offset by the trials already stored.

        (The same seed in a new process would replay the first session's random start-up
        trials: duplicate designs.)
        """
        import optuna
        from hydra.utils import instantiate
        from omegaconf import OmegaConf

        raw = None
        if self.config is not None:
            raw = OmegaConf.select(self.config, "hydra.sweeper.sampler")
        if raw is None:
            if self.sampler_cfg is None or isinstance(self.sampler_cfg, optuna.samplers.BaseSampler):
                return self.sampler_cfg
            raw = self.sampler_cfg
        raw = OmegaConf.to_container(raw, resolve=True) if OmegaConf.is_config(raw) else dict(raw)
        if not isinstance(raw, dict):
            raise TypeError(f"hydra.sweeper.sampler must be a mapping, got {raw!r}")
        task = os.environ.get("SLURM_ARRAY_TASK_ID", "")
        if raw.get("seed") is not None and (n_stored or task.isdigit()):
            # a worker of a job array: its own random start-up designs (task 0 draws a lone worker's)
            raw["seed"] = int(raw["seed"]) + n_stored + (1000 * int(task) if task.isdigit() else 0)
        return instantiate(raw)

    def _split(self, arguments: Sequence[str]):
        from hydra.core.override_parser.overrides_parser import OverridesParser

        parser = OverridesParser.create()
        lines = [f"{k}={v}" for k, v in self.params.items() if v is not None] + list(arguments)
        dists: dict[str, Any] = {}
        fixed: list[str] = []
        for ov in parser.parse_overrides(lines):
            key = ov.get_key_element()
            d = distribution_from_override(ov)
            if isinstance(d, str):
                dists.pop(key, None)
                fixed = [f for f in fixed if not f.startswith(key + "=")] + [f"{key}={d}"]
            else:
                fixed = [f for f in fixed if not f.startswith(key + "=")]
                dists[key] = d
        if not dists:
            raise ValueError("hydra.sweeper.params: no search space (interval/choice/range) given")
        return dists, fixed

    # --- the sweep -----------------------------------------------------------------------
    def sweep(self, arguments: list[str]) -> Any:
        import optuna
        from optuna.storages import RDBStorage

        dists, fixed = self._split(arguments)
        directions = self._directions()
        url = self._storage_url()
        # SQLite: wait for the file lock; a database server: check pooled connections before use
        # (a worker's connection may sit idle through a long trial and be closed by the server)
        storage = RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 120}} if url.startswith("sqlite")
                             else {"pool_pre_ping": True})
        config, launcher = self._set_up()
        name = self.study_name or f"tbexp-{config.get('study', 'optimize')}"
        try:
            n_stored = len([t for t in optuna.load_study(study_name=name, storage=storage).trials
                            if not _sibling_trial(t)])
        except KeyError:  # a new study
            n_stored = 0
        study = optuna.create_study(storage=storage, study_name=name, sampler=self._sampler(n_stored),
                                    directions=[optuna.study.StudyDirection[d.upper()] for d in directions],
                                    load_if_exists=True)
        if list(study.directions) != [optuna.study.StudyDirection[d.upper()] for d in directions]:
            raise ValueError(f"optuna study {name!r} in {url} has other directions; use another study_name")
        requeue_stale(study, stale_after=self.stale_after)
        checked = time.monotonic()
        from tbexp.tracking._mlflow import masked

        print(f"optuna study {name!r} in {masked(url)}: {len(study.trials)} trial(s) stored, n_trials={self.n_trials}")
        failures = launched = 0
        while True:
            if time.monotonic() - checked > STALE_CHECK_S:  # a worker that died meanwhile: its trial goes on here
                requeue_stale(study, stale_after=self.stale_after)
                checked = time.monotonic()
            with ask_lock(url, name):  # no two workers take the same last trial
                left = remaining_trials(study, self.n_trials)
                if left > 0:
                    batch = [study.ask(fixed_distributions=dists) for _ in range(min(left, self.n_jobs))]
            if left <= 0:
                break
            overrides = []
            from tbexp.experiment.jobs.scheduler import slurm_job_id

            job = slurm_job_id()
            for t in batch:
                t.set_user_attr(OWNER, _owner())
                if job:
                    t.set_user_attr(SLURM_JOB, job)
                chosen = [f"{k}={_fmt(t.params[k])}" for k in dists]
                overrides.append(tuple(fixed + chosen + [f"objective.trial={t.number}", f"objective.study={name}"]))
            self.validate_batch_is_legal(overrides)
            returns = launcher.launch(overrides, initial_job_idx=self.job_idx)
            self.job_idx += len(returns)
            launched += len(returns)
            for t, ret in zip(batch, returns, strict=False):
                try:
                    values = ret.return_value  # re-raises the job's exception
                    vals = [float(v) for v in (values if isinstance(values, (tuple, list)) else [values])]
                    if len(vals) != len(directions) or not all(math.isfinite(v) for v in vals):
                        raise ValueError(f"the job returned {values!r}, expected {len(directions)} finite value(s)")
                    study.tell(t, vals if len(vals) > 1 else vals[0])
                except Exception as exc:
                    failures += 1
                    log.error("optuna trial %d failed: %s: %s", t.number, type(exc).__name__, exc)
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
            if failures and failures > self.max_failure_rate * max(1, launched) and self.max_failure_rate < 1.0:
                raise RuntimeError(f"optuna: {failures} of {launched} trial(s) failed "
                                   f"(hydra.sweeper.max_failure_rate={self.max_failure_rate})")
        self._report(study, dists)
        return study

    def _report(self, study, dists) -> None:
        from .optimization import log_study, study_summary

        text = study_summary(study)
        print(text)
        config, _ = self._set_up()
        d = Path(config.hydra.sweep.dir)
        if not d.is_absolute():
            d = Path(config.hydra.runtime.cwd) / d
        d.mkdir(parents=True, exist_ok=True)
        (d / "optimization_results.txt").write_text(text + "\n")
        if self.figures:
            log_study(study, config, sweep_dir=d, top_k=self.top_k)


def _sibling_trial(t) -> bool:
    """A trial of another task of this worker's own SLURM job array (or one that was just asked
    for and has no owner yet): not a previous session's, so it does not offset the seed (task 0
    of a new array then draws a lone worker's designs, whichever task asked first)."""
    from optuna.trial import TrialState

    array = os.environ.get("SLURM_ARRAY_JOB_ID")
    if not array:
        return False
    if str(t.user_attrs.get(SLURM_JOB, "")).split("_")[0] == array:
        return True
    return t.state == TrialState.RUNNING and OWNER not in t.user_attrs


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)
