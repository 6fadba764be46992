"""tbexp.signal, tbexp.model and tbexp.record type-check with mypy (the [tool.mypy] section)."""

from __future__ import annotations

from pathlib import Path

import pytest


def test_signal_model_and_record_are_mypy_clean():
    api = pytest.importorskip("mypy.api")
    root = Path(__file__).resolve().parents[1]
    out, err, status = api.run(["--config-file", str(root / "pyproject.toml"),
                                str(root / "tbexp/signal"), str(root / "tbexp/model"), str(root / "tbexp/record.py")])
    assert status == 0, out + err
