"""The subcommands of ``tbexp``: one module each, with ``main(argv) -> int`` (argparse, I/O, exit codes).

The domain packages below hold library functions only; a command reads its arguments,
calls them and prints or writes the result. This package's face is the table of commands
(:data:`SUBCOMMANDS`), read by ``tbexp --help``, tab completion and :func:`tbexp.cli.main`
without importing any command.
"""

from __future__ import annotations

__all__ = ["SUBCOMMANDS", "NAMED_FIRST"]

#: name -> (module with ``main(argv) -> int``, one line for ``tbexp --help``)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("tbexp.cli.commands.simulate", "one simulated release and its T-B metrics (θ0 in deg; outputs with units)"),
    "analyzers": ("tbexp.cli.commands.analyzers", "list the installed analyzers: origin, version, parameters, metrics with units"),
    "new-analyzer": ("tbexp.cli.commands.new_analyzer", "create an analyzer plugin package from a template (NAME)"),
    "track": ("tbexp.cli.commands.video", "track one video into θ(t) in rad, ω in rad/s (docs/video.md)"),
    "render": ("tbexp.cli.commands.video", "render a synthetic video of a simulated release (fps in Hz, θ0 in deg)"),
    "identify": ("tbexp.cli.commands.identify", "identify ω0 (rad/s), λ (1/s), μ (rad/s²), r from a record"),
    "store": ("tbexp.cli.commands.store", "check the MLflow store, or rebuild it from the result cache (check|rebuild)"),
    "compile": ("tbexp.cli.commands.compile", "compile the numba kernels once into their cache (make setup runs it)"),
    "paper": ("tbexp.cli.commands.paper", "reproduce the paper's figures and numbers (Fig. 3, Fig. 4, Table 1)"),
}
#: subcommands whose module parses several commands: its ``main`` gets the name first (``track ARGS``)
NAMED_FIRST = frozenset({"track", "render", "identify"})
