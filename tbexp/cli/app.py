"""The study as a Hydra app: ``tbexp [OVERRIDE ...]`` and ``tbexp -m KEY=A,B ...``.

Hydra composes the config and launches the job(s); this module makes that behave as a
command line tool:

- the app is named ``tbexp`` (``hydra.job.name``: the help header, the job log
  ``tbexp.log``); ``tbexp --help`` lists the subcommands, the config groups, the config,
  Hydra's flags and the exit codes (``hydra/help=tbexp``, from :data:`SUBCOMMANDS`);
- the job log holds the job's output (``hydra/job_logging=tbexp``: plain messages on the
  terminal, info on stdout and warnings/errors on stderr, timestamped in the file);
- every job catches its own error, logs it as one line and records its outcome in
  ``<job dir>/tbexp_outcome.json``; after Hydra returns, :func:`run_app` turns the
  outcomes of every job (serial, joblib or submitit launchers alike) into the exit code;
- composition errors (an unknown key or case, a bad value) reach :func:`tbexp.cli.main`
  as exceptions (Hydra is run with ``HYDRA_FULL_ERROR`` set, which makes it re-raise);
- after composition every key is checked against the structured-config schema, so
  ``+case.barrier.restitutoin=0.5`` is an error that names ``case.barrier.restitution``;
- ``hydra.run.dir`` and ``hydra.sweep.dir`` live under ``runs_dir`` (resolver
  ``tbexp.runs_dir``);
- start-up shows a status line after 2 s; a multirun shows an overall bar over its jobs.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import traceback
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import OmegaConf

from ..progress import FileCountBar, Status
from ._hydra_conf import help_config, register
from ._keys import check_keys
from ._memo import job_store, memo_info, source_name
from ._report import DEBUG_ENV, EXIT_CODES, exit_code, one_line

__all__ = ["run_app", "hydra_app", "task", "OutcomeCallback", "OUTCOME_FILE", "combine_codes", "help_config", "job_count"]

log = logging.getLogger("tbexp")

OUTCOME_FILE = "tbexp_outcome.json"
LAUNCH_ENV = "TBEXP_LAUNCH_ID"
#: the order in which one job's code wins over another's in a multirun
_SEVERITY = (130, 1, 2, 4, 5, 3, 0)

_OUTCOMES: list[dict] = []  # outcomes of the jobs run in this process
_SWEEP: dict[str, Any] = {}  # set by OutcomeCallback in the launching process
_STATUS: list[Status] = []  # status lines to stop when the next stretch starts


def _runs_dir(value: Any) -> str:
    return "runs" if value in (None, "", "None", "null") else str(value)


OmegaConf.register_new_resolver("tbexp.runs_dir", _runs_dir, replace=True)


def injected_overrides(args: Sequence[str]) -> list[str]:
    """Hydra overrides that make the app ``tbexp`` (each left out when the user sets it)."""
    def given(*prefixes: str) -> bool:
        return any(a.lstrip("+~").startswith(prefixes) for a in args)

    out = []
    if not given("hydra/help=", "hydra.help"):
        out.append("hydra/help=tbexp")
    if not given("hydra/job_logging=", "hydra.job_logging"):
        out.append("hydra/job_logging=tbexp")
    if not given("hydra.job.name="):
        out.append("hydra.job.name=tbexp")
    out.append("+hydra.callbacks.tbexp_outcome._target_=tbexp.cli.app.OutcomeCallback")
    return out


#: Hydra's flags that take a value (``--info`` takes one of its choices if it follows).
_VALUE_FLAGS = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
                "--config-dir", "-cd", "--experimental-rerun"}
_INFO_CHOICES = {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}


def hydra_argv(args: Sequence[str], injected: Sequence[str]) -> list[str]:
    """The command line for Hydra: its flags first, then the user's overrides, then ``injected``.

    Hydra reads the overrides as one run of positional arguments, so overrides split by a
    flag (``tbexp case=case2 --cfg job``, as Hydra's docs write it, plus the overrides tbexp
    adds) would be refused as "unrecognized arguments".

    Examples
    --------
    >>> hydra_argv(["case=case2", "--cfg", "job", "repeats=1"], ["hydra.job.name=tbexp"])
    ['--cfg', 'job', 'case=case2', 'repeats=1', 'hydra.job.name=tbexp']
    """
    flags: list[str] = []
    overrides: list[str] = []
    it = iter(range(len(args)))
    for i in it:
        a = args[i]
        if a == "--":
            overrides.extend(args[i + 1:])
            break
        if not a.startswith("-"):
            overrides.append(a)
            continue
        flags.append(a)
        if "=" in a:
            continue
        nxt = args[i + 1] if i + 1 < len(args) else None
        if nxt is not None and (a in _VALUE_FLAGS or a in ("--info", "-i") and nxt in _INFO_CHOICES):
            flags.append(nxt)
            next(it, None)
    return [*flags, *overrides, *injected]


# --- the job ----------------------------------------------------------------------------------
def _job_dir() -> Path | None:
    try:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            return Path(HydraConfig.get().runtime.output_dir)
    except Exception:  # noqa: BLE001 - outside a Hydra job
        return None
    return None


def _record(outcome: dict) -> None:
    """Keep a job's outcome (in this process, and in its Hydra job folder for other launchers).

    Besides ``tbexp_outcome.json``, a copy named after the launch is written: two launches that
    share a sweep folder (two identical sweeps started in the same second) overwrite each
    other's ``tbexp_outcome.json``, never that copy. A folder that cannot be written (a full
    disk) is one warning: it never hides the job's own error.
    """
    _OUTCOMES.append(outcome)
    d = _job_dir()
    if d is not None:
        text = json.dumps(outcome)
        try:
            d.mkdir(parents=True, exist_ok=True)
            (d / OUTCOME_FILE).write_text(text)
            if outcome.get("launch"):
                (d / f".{OUTCOME_FILE}.{outcome['launch']}").write_text(text)
        except OSError as exc:
            log.warning("tbexp: could not write the job's outcome into %s (%s); exit code %s", d,
                        exc.strerror or exc, outcome.get("code"))


def _overrides() -> list[str]:
    try:
        from hydra.core.hydra_config import HydraConfig

        return [str(o) for o in HydraConfig.get().overrides.task] if HydraConfig.initialized() else []
    except Exception:  # noqa: BLE001
        return []


def task(cfg: Any) -> Any:
    """The Hydra task function: one job; records its outcome and never raises an ``Exception``.

    Returns what :func:`~tbexp.experiment.jobs.job.run_job` returns (a sweeper may use it), or
    ``None`` when the job failed: its error is logged as one line (with the traceback if it
    is unexpected or ``--debug`` is on) and its exit code is in ``tbexp_outcome.json``.
    """
    for status in _STATUS:
        status.stop()
    base = {"launch": os.environ.get(LAUNCH_ENV), "overrides": _overrides(), "job_dir": str(_job_dir() or ""),
            "source": source_name(cfg)}
    try:
        from ..experiment.jobs.job import run_job

        check_keys(cfg)
        objective = bool(cfg.get("objective"))
        if objective:  # a design study: tests at the target energies too (tbexp.design.objective)
            from ..design.objective import with_target_angles

            cfg = with_target_angles(cfg)
        result = run_job(cfg)
    except KeyboardInterrupt:
        _record({**base, "code": 130, "error": "interrupted", "failed": None})
        raise
    except Exception as exc:  # noqa: BLE001 - every error of the job becomes its outcome
        code = exit_code(exc)
        if code == 1 or os.environ.get(DEBUG_ENV):
            log.error("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip())
        log.error("tbexp: %s: %s", {1: "internal error", 5: "skipped (exit 5)"}.get(code, "error"), one_line(exc))
        _record({**base, "code": code, "error": one_line(exc), "failed": None})
        return None
    failed = int(result.get("failed", 0) or 0)
    if failed:
        log.warning("tbexp: %d test(s) failed (exit 3; their results and reasons are kept)", failed)
    _record({**base, "code": 3 if failed else 0, "error": None, "failed": failed, "run_id": result.get("run_id"),
             **job_store(result.get("cfg") or {})})
    if objective:  # the sweeper wants the objective value(s)
        from ..design.objective import objective_from_job

        return objective_from_job(result, cfg)
    return result


# --- a multirun: where its jobs are, how many, the overall bar ------------------------------
def job_count(config: Any) -> int | None:
    """The number of jobs of a multirun with the basic sweeper (``n_trials`` for others), if known."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    hc = config.hydra
    target = str(OmegaConf.select(hc, "sweeper._target_", default="") or "")
    if "BasicSweeper" not in target:
        n = OmegaConf.select(hc, "sweeper.n_trials", default=None)
        return int(n) if isinstance(n, int) else None
    sweeps: dict[str, str] = {}
    params = OmegaConf.select(hc, "sweeper.params", default=None) or {}
    for k, v in params.items():
        sweeps[str(k)] = f"{k}={v}"
    for o in hc.overrides.task:
        sweeps[str(o).split("=", 1)[0].lstrip("+~")] = str(o)
    total = 1
    for o in OverridesParser.create().parse_overrides(list(sweeps.values())):
        if o.is_sweep_override():
            try:
                total *= len(list(o.sweep_string_iterator()))
            except Exception:  # noqa: BLE001 - an interval sweep has no count
                return None
    return total


_OF_THIS_LAUNCH: set[Path] = set()  # outcome files already seen to belong to this launch


def _this_launch(path: Path, launch: str | None) -> bool:
    if path not in _OF_THIS_LAUNCH:
        try:
            if json.loads(path.read_text()).get("launch") != launch:
                return False  # (an earlier launch's file may still be overwritten by this one)
        except (OSError, ValueError):
            return False
        _OF_THIS_LAUNCH.add(path)
    return True


class OutcomeCallback(Callback):
    """In the launching process: remember the sweep dir, show the overall bar over its jobs."""

    def on_multirun_start(self, config: Any, **kwargs: Any) -> None:
        for status in _STATUS:
            status.stop()
        d = Path(str(config.hydra.sweep.dir))
        d = d if d.is_absolute() else Path(str(config.hydra.runtime.cwd)) / d
        launch = os.environ.get(LAUNCH_ENV)
        try:
            total = job_count(config)
        except Exception:  # noqa: BLE001 - an unknown count only changes how the bar looks
            total = None
        bar = FileCountBar(d, f"**/{OUTCOME_FILE}", total, accept=lambda p: _this_launch(p, launch),
                           desc="tbexp jobs", enabled=bool(config.get("progress", True)))
        _SWEEP.update(dir=d, bar=bar, memo=memo_info(config, total))
        bar.start()

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        bar = _SWEEP.get("bar")
        if bar is not None:
            bar.stop()
        # the other callbacks' end hooks run after this one (the sweep summary): say so if long
        if config.get("progress", True):
            _STATUS.append(Status("finishing the multirun (sweep summary)", after=2.0))
            _STATUS[-1].start()


def combine_codes(codes: Sequence[int]) -> int:
    """One exit code for several jobs: the most severe (130, 1, 2, 4, 5, 3, then 0)."""
    for code in _SEVERITY:
        if code in codes:
            return code
    return max(codes) if codes else 0


def _sweep_outcomes(launch: str) -> list[dict]:
    d = _SWEEP.get("dir")
    if d is None:
        return []
    out = []
    for f in sorted(Path(d).glob(f"**/.{OUTCOME_FILE}.{launch}")) or sorted(Path(d).glob(f"**/{OUTCOME_FILE}")):
        try:
            o = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if o.get("launch") == launch:
            out.append(o)
    return out


def _summarise(outcomes: list[dict]) -> None:
    bad = [o for o in outcomes if o.get("code")]
    if not bad:
        return
    print(f"tbexp: {len(outcomes)} jobs, {len(outcomes) - len(bad)} ok; exit {combine_codes([o['code'] for o in bad])}:",
          file=sys.stderr)
    for o in bad:
        what = o.get("error") or EXIT_CODES.get(o["code"], "")
        print(f"  {' '.join(o.get('overrides') or []) or '(no overrides)'}: exit {o['code']}: {what}", file=sys.stderr)


def hydra_app():
    """The ``@hydra.main`` app over the shipped configs (reads ``sys.argv``)."""
    import hydra

    from ..model.cases import conf_dir

    return hydra.main(version_base=None, config_path=str(conf_dir()), config_name="config")(task)


def run_app(args: list[str], *, debug: bool, startup: Status | None = None, memo: Any = None) -> int:
    """Run the Hydra app with ``args``; the exit code of all its jobs (errors propagate).

    ``startup`` is a running status line, stopped when the first job (or the multirun) starts.
    ``memo`` is the :class:`~tbexp.experiment.cache.memo.Snapshot` of a multirun taken at start:
    a multirun in which everything succeeded writes its rerun memo.
    """
    register()
    if startup is not None:
        _STATUS.append(startup)
    launch = uuid.uuid4().hex
    saved_env = {k: os.environ.get(k) for k in ("HYDRA_FULL_ERROR", LAUNCH_ENV, DEBUG_ENV)}
    saved_argv = sys.argv
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises: main() reports errors as one line
    os.environ[LAUNCH_ENV] = launch
    if debug:
        os.environ[DEBUG_ENV] = "1"
    else:
        os.environ.pop(DEBUG_ENV, None)
    sys.argv = [saved_argv[0] if saved_argv else "tbexp", *hydra_argv(args, injected_overrides(args))]
    _OUTCOMES.clear()
    _SWEEP.clear()
    from ..experiment.cache.memo import SWEEP_END

    SWEEP_END.clear()
    try:
        hydra_app()()
    finally:
        for status in _STATUS:
            status.stop()
        _STATUS.clear()
        if _SWEEP.get("bar") is not None:
            _SWEEP["bar"].stop()
        sys.argv = saved_argv
        for k, v in saved_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    outcomes = _sweep_outcomes(launch) if _SWEEP else [o for o in _OUTCOMES if o.get("launch") == launch]
    if _SWEEP:
        _summarise(outcomes)
    code = combine_codes([int(o["code"]) for o in outcomes])
    if memo is not None:
        from ..experiment.cache.locks import RECEIVED

        if code == 0 and not RECEIVED:
            from ._memo import write_memo

            write_memo(memo, _SWEEP.get("memo"), outcomes, debug)
    return code
