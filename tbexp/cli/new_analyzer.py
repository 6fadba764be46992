"""``tbexp new-analyzer NAME``: a plugin package from the template (:mod:`tbexp.analyzers.template`)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    from ..analyzers.template import main as template_main

    return int(template_main(list(argv or [])) or 0)
