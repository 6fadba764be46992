"""Artifacts as files: figures to PNG, text as UTF-8, CSV text read back with numbers parsed."""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .base import Artifact

__all__ = ["FIGURE_DPI", "to_png", "write_artifacts", "read_csv_text"]

#: The resolution of every figure tbexp writes as PNG (dots per inch; the config key
#: ``figures.dpi`` takes its default from here).
FIGURE_DPI = 110


def to_png(content: Any, dpi: int = FIGURE_DPI) -> bytes:
    """PNG bytes of a Figure (or of what a factory returns); bytes pass through.

    Parameters
    ----------
    content : bytes, matplotlib.figure.Figure or callable
        The figure, its PNG bytes, or a factory of either.
    dpi : int
        Resolution.
    """
    if callable(content) and not hasattr(content, "savefig"):
        content = content()
    if isinstance(content, (bytes, bytearray)):
        return bytes(content)
    buf = io.BytesIO()
    content.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def write_artifacts(directory: Path, artifacts: Mapping[str, Artifact], dpi: int = FIGURE_DPI) -> None:
    """Write artifacts into ``directory`` (text as UTF-8, figures as PNG).

    Parameters
    ----------
    directory : pathlib.Path
        Where to write.
    artifacts : mapping of str to Artifact
        ``{relative path: text, PNG bytes, a Figure or a factory of one}``.
    dpi : int
        Resolution of the figures.
    """
    for name, content in artifacts.items():
        p = directory / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if callable(content) and not hasattr(content, "savefig"):
            content = content()
        if isinstance(content, str):
            p.write_text(content)
        else:
            p.write_bytes(to_png(content, dpi))


def read_csv_text(text: str) -> list[dict[str, Any]]:
    """Rows of a CSV artifact with numbers parsed.

    Parameters
    ----------
    text : str
        CSV with a header row.
    """
    import csv

    rows = []
    for r in csv.DictReader(io.StringIO(text)):
        out: dict[str, Any] = {}
        for k, v in r.items():
            try:
                out[k] = float(v)
            except (TypeError, ValueError):
                out[k] = v
        rows.append(out)
    return rows

