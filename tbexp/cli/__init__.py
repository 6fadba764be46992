"""The ``tbexp`` command: the Hydra app (the study) and the utility subcommands.

    tbexp case=case2                         one case over its grid (Hydra overrides)
    tbexp -m case=case1,case2,case3          a multirun; any key can be swept
    tbexp simulate case2 11.2                one simulated release and its T-B metrics, with units
    tbexp analyzers                          the installed analyzers (origin, parameters, metrics)
    tbexp new-analyzer NAME                  an analyzer plugin package from a template
    tbexp track VIDEO [...]                  track one video (docs/video.md)
    tbexp render VIDEO [...]                 render a synthetic video of a simulated release
    tbexp identify ...                       system identification (docs/identification.md)
    tbexp store check|rebuild                check the MLflow store / relog it from the result cache
    tbexp paper [--quick]                    the paper's figures and numbers

Every subcommand's code lives in a module of :mod:`tbexp.cli.commands` (``main(argv) -> int``;
``track`` and ``render`` share :mod:`~tbexp.cli.commands.video`), imported only when it runs, so
``tbexp --help`` stays fast; the domain packages below hold library functions only. ``main()`` is the only place
that turns an error into an exit code (the contract, also in ``tbexp --help``):

====  =====================================================================
0     every test succeeded
1     unexpected internal error (the traceback is printed)
2     could not start: usage, config or validation error, unusable store
3     the job(s) finished but some tests failed (results kept)
4     tracking/MLflow failed after the tests (results kept in the cache)
130   interrupted (Ctrl-C, SIGTERM); results so far kept
====  =====================================================================

A user mistake is one line on stderr naming the key, file or value; ``--debug`` (anywhere
on the command line) or ``HYDRA_FULL_ERROR=1`` adds the traceback.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from ._report import DEBUG_ENV, EXIT_CODES, exit_code, report
from .commands import NAMED_FIRST, SUBCOMMANDS

__all__ = ["main", "SUBCOMMANDS", "EXIT_CODES", "INFO_FLAGS", "exit_code", "run_subcommand", "debug_requested",
           "starts_jobs", "memo_candidate", "rerun_memo", "NAMED_FIRST"]

def debug_requested(argv: Sequence[str]) -> bool:
    """``--debug`` on the command line or ``HYDRA_FULL_ERROR`` set: show tracebacks."""
    return "--debug" in argv or os.environ.get("HYDRA_FULL_ERROR", "") not in ("", "0")


#: flags with which the Hydra app only prints something (no job starts)
INFO_FLAGS = ("--help", "-h", "--hydra-help", "--cfg", "-c", "--info", "-i", "--shell-completion", "-sc")


def starts_jobs(args: Sequence[str]) -> bool:
    """Whether ``tbexp ARGS`` runs the study (rather than printing help, config or completions)."""
    return not any(a.split("=", 1)[0] in INFO_FLAGS for a in args)


def memo_candidate(args: Sequence[str]) -> bool:
    """Whether ``tbexp ARGS`` is a multirun whose rerun memo may answer it (:mod:`tbexp.experiment.cache.memo`)."""
    return (starts_jobs(args) and any(a in ("-m", "--multirun") for a in args)
            and not any(a.lstrip("+~").startswith("hydra.verbose") or a.startswith("--experimental-rerun")
                        for a in args))


def rerun_memo(args: Sequence[str], *, debug: bool):
    """``(snapshot, hit)``: a hit has printed the previous run's summary; else the memo is removed.

    Checked before Hydra, OmegaConf, numpy or MLflow are imported. ``TBEXP_RERUN=full``
    skips the check (the normal path, which writes a new memo when it succeeds).
    """
    from ..errors import ConfigError
    from ..experiment.cache import memo

    try:
        mode = memo.rerun_mode()
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    snap = memo.Snapshot.take(args)
    if mode == "memo":
        doc, why = memo.lookup(snap)
        if doc is not None:
            print(memo.hit_text(doc), flush=True)
            return snap, True
        if debug:
            print(f"tbexp: rerun memo: {why}; taking the normal path", file=sys.stderr)
    memo.forget(snap)
    snap.extra["code"] = memo.code_digest(snap.sys_path)  # a memo is written only if it is the same at the end
    return snap, False


def run_subcommand(name: str, argv: list[str]) -> int:
    """Import the subcommand's module (only now) and run its ``main``."""
    import importlib

    module = importlib.import_module(SUBCOMMANDS[name][0])
    return int(module.main([name, *argv] if name in NAMED_FIRST else argv) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tbexp`` console script; returns the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = debug_requested(args)
    args = [a for a in args if a != "--debug"]
    try:
        if args and args[0] in SUBCOMMANDS:
            saved = os.environ.get(DEBUG_ENV)
            if debug:
                os.environ[DEBUG_ENV] = "1"  # subcommands that report errors themselves re-raise
            try:
                return run_subcommand(args[0], args[1:])
            finally:
                if saved is None:
                    os.environ.pop(DEBUG_ENV, None)
                else:
                    os.environ[DEBUG_ENV] = saved
        snap = None
        if memo_candidate(args):
            snap, hit = rerun_memo(args, debug=debug)
            if hit:
                return 0
        startup = None
        if starts_jobs(args):  # a status line if the start-up (imports, composition) takes > 2 s
            from ..progress import Status

            startup = Status("starting (importing, composing the config)", after=2.0)
            startup.start()
        from ..experiment.cache.locks import RECEIVED, interrupts_as_keyboard_interrupt

        interrupts_as_keyboard_interrupt()
        try:
            from ._completion import complete, is_query

            if is_query(args):  # tab completion: Hydra's words and the subcommands
                return complete(args)
            from .app import run_app

            code = run_app(args, debug=debug, startup=startup, memo=snap)
            # a Ctrl-C/SIGTERM whose KeyboardInterrupt something swallowed still ends as interrupted
            return 130 if RECEIVED and code in (0, 3) else code
        finally:
            if startup is not None:
                startup.stop()
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2, already printed)
        if exc.code is None or isinstance(exc.code, int):
            return int(exc.code or 0)
        return report(exc, debug=debug)
    except BrokenPipeError:  # `tbexp --help | head`: the reader left; no error (the Python docs' recipe)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except BaseException as exc:  # noqa: BLE001 - the one place that maps errors to exit codes
        return report(exc, debug=debug)

