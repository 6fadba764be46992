"""The configs tbexp stores in Hydra's ConfigStore: ``hydra/help=tbexp`` and ``hydra/job_logging=tbexp``.

The help lists the subcommands, the config groups, the config, Hydra's flags and the exit
codes; the job logging puts plain messages on the terminal (info on stdout, warnings and
errors on stderr) and timestamped ones in the job's ``tbexp.log``. :func:`register` stores
them (and the structured-config schemas) before the app composes; :mod:`tbexp.cli.app` runs it.
"""

from __future__ import annotations

import logging

from ._report import EXIT_CODES

__all__ = ["config_groups", "help_config", "job_logging_config", "BelowWarning", "register"]


# --- configs registered in Hydra's ConfigStore ----------------------------------------------
def config_groups() -> dict[str, list[str]]:
    """The shipped config groups and their options, without the ``_``-prefixed bases (``case/_base``)."""
    from ..model.cases import conf_dir

    root = conf_dir()
    out = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        options = sorted(f.stem for f in d.glob("*.yaml") if not f.stem.startswith("_"))
        if options:
            out[d.name] = options
    return out


def help_config() -> dict:
    """The ``hydra/help=tbexp`` node: subcommands, config groups, config, flags, exit codes."""
    from .commands import SUBCOMMANDS

    subs = "\n".join(f"  {name:10s} {text}" for name, (_, text) in SUBCOMMANDS.items())
    groups = "\n".join(f"{group}: {', '.join(options)}" for group, options in config_groups().items())
    codes = "\n".join(f"  {code:<4d} {text}" for code, text in EXIT_CODES.items())
    template = (
        "${hydra.help.header}\n"
        "Usage:\n"
        "  tbexp [OVERRIDE ...]            run the study (one Hydra job), e.g. tbexp case=case3 repeats=4\n"
        "  tbexp -m KEY=A,B [...]          a multirun (sweep), e.g. tbexp -m case=case1,case2,case3\n"
        "  tbexp SUBCOMMAND --help         help of a subcommand\n\n"
        "== Subcommands ==\n" + subs + "\n\n"
        "== Configuration groups ==\n"
        "Compose your configuration from those groups (group=option)\n\n" + groups + "\n\n"
        "== Config ==\n"
        "Override anything in the config (foo.bar=value); units: angles in deg, times in s, rates in Hz\n\n"
        "$CONFIG\n"
        "== Flags ==\n"
        "  --debug    show the traceback of an error (also: HYDRA_FULL_ERROR=1)\n"
        "$FLAGS_HELP\n\n"
        "== Exit codes ==\n" + codes + "\n\n"
        "${hydra.help.footer}\n"
    )
    return {
        "app_name": "tbexp",
        "header": "tbexp: time-bandwidth experiments on a pendulum with a barrier and magnets (a Hydra app).\n",
        "footer": "Hydra's own help: tbexp --hydra-help. Docs: README.md and docs/.",
        "template": template,
    }


def job_logging_config() -> dict:
    """The ``hydra/job_logging=tbexp`` node: the job's output on the terminal and in ``tbexp.log``."""
    return {
        "version": 1,
        "formatters": {
            "plain": {"format": "%(message)s"},
            "detailed": {"format": "[%(asctime)s][%(name)s][%(levelname)s] - %(message)s"},
        },
        "filters": {"info_only": {"()": "tbexp.cli._hydra_conf.BelowWarning"}},
        "handlers": {
            "console": {"class": "logging.StreamHandler", "formatter": "plain", "stream": "ext://sys.stdout",
                        "filters": ["info_only"]},
            "errors": {"class": "logging.StreamHandler", "formatter": "plain", "stream": "ext://sys.stderr",
                       "level": "WARNING"},
            "file": {"class": "logging.FileHandler", "formatter": "detailed",
                     "filename": "${hydra.runtime.output_dir}/${hydra.job.name}.log"},
        },
        "root": {"level": "INFO", "handlers": ["console", "errors", "file"]},
        "disable_existing_loggers": False,
    }


class BelowWarning(logging.Filter):
    """Pass DEBUG and INFO records only (warnings and errors go to stderr)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno < logging.WARNING


def register() -> None:
    """Store the schemas and the help/logging configs (idempotent)."""
    from hydra.core.config_store import ConfigStore

    from ..experiment.config.schema import register_schemas

    register_schemas()
    cs = ConfigStore.instance()
    cs.store(group="hydra/help", name="tbexp", node=help_config())
    cs.store(group="hydra/job_logging", name="tbexp", node=job_logging_config())
