"""``tbexp paper ...``: delegates to :func:`tbexp.paper.main` (docs/reproducing-the-paper.md)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    from ..paper import main as paper_main

    return int(paper_main(list(argv or [])) or 0)
