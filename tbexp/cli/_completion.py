"""Tab completion: Hydra's (``tbexp -sc install=bash``) plus the subcommand names.

Hydra's completion script asks ``tbexp -sc query=bash`` with the line in ``COMP_LINE``.
For the first word the subcommands that match are offered before Hydra's overrides; after
a subcommand nothing is offered (the shell falls back to file names).
"""

from __future__ import annotations

import contextlib
import io
import os
from collections.abc import Sequence

__all__ = ["is_query", "complete", "subcommand_choices"]


def is_query(args: Sequence[str]) -> bool:
    """True for ``-sc query=SHELL`` / ``--shell-completion query=SHELL``."""
    return any(a in ("-sc", "--shell-completion") for a in args) and any(a.startswith("query=") for a in args)


def subcommand_choices(line: str) -> tuple[list[str], bool]:
    """``(names, only)``: subcommands that complete ``line``; ``only`` when Hydra has nothing to add."""
    from .commands import SUBCOMMANDS

    words = line.split()[1:]  # without the program name
    if words and words[0] in SUBCOMMANDS and (len(words) > 1 or line.endswith(" ")):
        return [], True  # inside a subcommand: its own arguments, not Hydra overrides
    if len(words) > 1 or (words and line.endswith(" ")):
        return [], False
    current = words[0] if words else ""
    return [name for name in SUBCOMMANDS if name.startswith(current)], False


def complete(args: Sequence[str]) -> int:
    """Print the completions for ``$COMP_LINE`` (Hydra's plus the subcommands)."""
    from .app import register

    names, only = subcommand_choices(os.environ.get("COMP_LINE", ""))
    shell = next(a for a in args if a.startswith("query=")).split("=", 1)[1]
    sep = "\n" if shell == "fish" else " "
    hydra_words: list[str] = []
    if not only:
        import sys

        from .app import hydra_app

        register()
        buf = io.StringIO()
        saved = sys.argv
        sys.argv = [saved[0] if saved else "tbexp", *args]
        try:
            with contextlib.redirect_stdout(buf):
                hydra_app()()
        finally:
            sys.argv = saved
        hydra_words = buf.getvalue().split()
    print(sep.join([*names, *hydra_words]))
    return 0
