"""``tbexp analyzers``: the installed analyzer plugins (entry points ``tbexp.analyzers``)."""

from __future__ import annotations

import argparse
from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    argparse.ArgumentParser(
        prog="tbexp analyzers",
        description="List the installed analyzer plugins: name, the analyzers it requires, version, module.",
    ).parse_args(argv)
    from ..analyzers import available_analyzers

    for name, an in sorted(available_analyzers().items()):
        print(f"{name:20s} requires={list(an.requires)} version={an.version} ({type(an).__module__})")
    return 0
