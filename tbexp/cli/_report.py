"""Errors to exit codes and one-line messages (the only place that decides either).

A user mistake (a config key, a value, a file, a case name) is one line on stderr that
names it, with a "did you mean" where a near match exists; the traceback is shown only
with ``--debug`` or ``HYDRA_FULL_ERROR=1``. An unexpected error (exit 1) always shows it.
"""

from __future__ import annotations

import difflib
import errno
import sys
import traceback
from collections.abc import Iterable

__all__ = ["DEBUG_ENV", "EXIT_CODES", "exit_code", "one_line", "report", "did_you_mean", "schema_fields"]

#: set (to 1) while ``--debug`` is on, for code that reports errors itself (jobs, subcommands)
DEBUG_ENV = "TBEXP_DEBUG"

EXIT_CODES = {
    0: "every test succeeded",
    1: "unexpected internal error",
    2: "could not start (usage, config or validation error, unusable store): nothing ran",
    3: "finished, but some tests failed (results kept)",
    4: "tracking/MLflow failed after the tests (results kept in the cache)",
    5: "skipped: another live process is running this job on the same store (rerun after it ends)",
    130: "interrupted (results so far kept)",
}

def did_you_mean(word: str, candidates: Iterable[str], prefix: str = "") -> str:
    """``" (did you mean PREFIX+x?)"`` for the closest candidate, or ``""``."""
    close = difflib.get_close_matches(str(word), sorted({str(c) for c in candidates}), n=1, cutoff=0.6)
    return f" (did you mean {prefix}{close[0]}?)" if close else ""


def schema_fields(object_type) -> list[str]:
    """Field names of a structured-config node type (a dataclass), else ``[]``."""
    import dataclasses

    if object_type is not None and dataclasses.is_dataclass(object_type):
        return [f.name for f in dataclasses.fields(object_type)]
    return []


def _is_config_exception(exc: BaseException) -> bool:
    mod = type(exc).__module__ or ""
    return mod.startswith(("hydra.", "omegaconf."))


def _uncompleted_job(exc: BaseException) -> tuple[str, str, str] | None:
    """``(job id, state, log file)`` when ``exc`` is submitit's "job produced no result" (a SLURM job
    cancelled, timed out, preempted or killed); None otherwise."""
    cls = getattr(sys.modules.get("submitit.core.utils"), "UncompletedJobError", None)
    if not (isinstance(cls, type) and isinstance(exc, cls)):
        return None
    import re

    text = str(exc)
    job = re.search(r"Job (\S+)", text)
    state = re.search(r"\(state: ([^)]*)\)", text)
    pkl = re.search(r"with path (\S+)_result\.pkl", text)
    return (job.group(1) if job else "?", state.group(1).strip() if state else "unknown",
            f"{pkl.group(1)}_log.err" if pkl else "")


#: SLURM states of a job that was stopped from outside (not a failure of its work)
STOPPED_STATES = ("CANCELLED", "TIMEOUT", "PREEMPTED", "DEADLINE")


def exit_code(exc: BaseException) -> int:
    """The exit code of the contract for an exception that ended the command."""
    if isinstance(exc, KeyboardInterrupt):
        return 130
    job = _uncompleted_job(exc)
    if job is not None and job[1].startswith(STOPPED_STATES):
        return 130  # scancel, the time limit: interrupted, like Ctrl-C
    from ..errors import AnalyzerError, ConfigError, JobBusy, MLflowError, SourceError, StoreError

    if isinstance(exc, JobBusy):
        return 5
    if isinstance(exc, MLflowError):
        return 4
    if isinstance(exc, (ConfigError, SourceError, StoreError, AnalyzerError)) or _is_config_exception(exc):
        return 2
    if isinstance(exc, OSError) and exc.errno in _WRITE_ERRNOS:
        return 2  # a folder or file that cannot be written (read-only, full): before the work, or it names it
    if isinstance(exc, ValueError) and getattr(exc, "tbexp_stage", None) == "prepare":
        return 2  # raised while validating the job, before any test
    if isinstance(exc, SystemExit) and not isinstance(exc.code, int):
        return 2  # a usage message
    return 1


#: errno values of a file system that cannot take a write: read-only, no permission, full, over quota
_WRITE_ERRNOS = (errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC, errno.EDQUOT)


def _hydra_message(exc: BaseException) -> str | None:
    """A one-line message for Hydra's composition errors, with a "did you mean"."""
    from hydra.errors import MissingConfigException, OverrideParseException

    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file and exc.options is not None:
        group, _, name = str(exc.missing_cfg_file).rpartition("/")
        opts = [str(o) for o in exc.options if not str(o).startswith("_")]  # not the internal bases (case/_base)
        return (f"{group}={name}: no config {name!r} in group {group!r}{did_you_mean(name, opts)}; "
                f"available: {', '.join(opts)}")
    if isinstance(exc, OverrideParseException):
        return f"cannot parse the override {exc.override!r}: {exc.message.splitlines()[0]}"
    cause = exc.__cause__
    key = getattr(cause, "full_key", None)
    if cause is not None and key and type(cause).__name__ == "ConfigAttributeError":
        parent, _, leaf = str(key).rpartition(".")
        fields = schema_fields(getattr(cause, "object_type", None))
        hint = did_you_mean(leaf, fields, prefix=f"{parent}." if parent else "")
        if not fields:  # a free-form mapping (Dict[str, Any]): adding keys with + is how it is used
            plus = [ln.strip() for ln in str(exc).splitlines() if ln.strip().startswith("To append")]
            return f"{key}: not in the config ({parent} is a free-form mapping)" + (f"; {plus[0]}" if plus else "")
        listing = f"; valid keys here: {', '.join(fields)}" if not hint else ""
        return f"{key}: unknown config key{hint}{listing}"
    if cause is not None and key:
        msg = getattr(cause, "msg", None) or str(cause)
        return f"{key}: {str(msg).splitlines()[0]}"
    return None


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (Hydra's multi-line errors condensed)."""
    msg = None
    if _is_config_exception(exc):
        try:
            msg = _hydra_message(exc)
        except Exception:  # noqa: BLE001 - fall back to the plain message
            msg = None
    if msg is None and isinstance(exc, OSError) and exc.errno in _WRITE_ERRNOS and exc.filename:
        msg = f"cannot write {exc.filename}: {exc.strerror} (errno {exc.errno}); nothing more was run"
    if msg is None:
        text = exc.code if isinstance(exc, SystemExit) else str(exc)
        msg = " ".join(part.strip() for part in str(text).splitlines() if part.strip()) or type(exc).__name__
    return str(msg)


def report(exc: BaseException, *, debug: bool, stream=None) -> int:
    """Print ``exc`` as the command's error (one line; the traceback if debugging or unexpected)."""
    stream = stream or sys.stderr
    code = exit_code(exc)
    job = _uncompleted_job(exc)
    if job is not None:  # a SLURM job ended without a result: which, why, where its log is
        log = f"; its log: {job[2]}" if job[2] else ""
        print(f"tbexp: {'interrupted' if code == 130 else 'error'}: job {job[0]} ended without a result "
              f"(state: {job[1]}){log}; completed tests are kept (rerun the same command to resume)", file=stream)
        return code
    if code == 130:
        print("tbexp: interrupted; completed tests are kept (rerun the same command to resume)", file=stream)
        return code
    if debug or code == 1:
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=stream)
    kind = {1: "internal error", 5: "skipped (exit 5)"}.get(code, "error")
    print(f"tbexp: {kind}: {one_line(exc)}", file=stream)
    return code
