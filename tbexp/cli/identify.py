"""``tbexp identify ...``: delegates to :func:`tbexp.identify.cli.main` (docs/identification.md)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    from ..identify.cli import main as identify_main

    return int(identify_main(["identify", *(argv or [])]) or 0)
