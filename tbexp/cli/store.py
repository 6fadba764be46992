"""``tbexp store check|rebuild``: inspect or rebuild the MLflow store (:mod:`tbexp.experiment.store_cmd`)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    from ..experiment.store_cmd import main as store_main

    return int(store_main(list(argv or [])) or 0)
