"""``tbexp analyzers``: the installed analyzers (delegates to :mod:`tbexp.analyzers.cli`)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    from ..analyzers.cli import main as analyzers_main

    return int(analyzers_main(list(argv or [])) or 0)
