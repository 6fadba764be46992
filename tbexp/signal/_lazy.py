"""Heavy scipy modules imported on first use, so that ``import tbexp.signal`` stays light."""

from __future__ import annotations

from types import ModuleType


def scipy_fft() -> ModuleType:
    """``scipy.fft`` (importing it pulls in scipy.special: about half a second)."""
    import scipy.fft

    return scipy.fft
