"""``tbexp render ...``: delegates to :func:`tbexp.sources.video.cli.main` (docs/video.md)."""

from __future__ import annotations

from typing import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    from ..sources.video.cli import main as video_main

    return int(video_main(["render", *(argv or [])]) or 0)
