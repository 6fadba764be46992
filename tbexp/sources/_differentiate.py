"""θ' and θ'' from a measured angle, the paper's chain (appendix A3).

Uses ``tbexp.signal.differentiate.velocity_acceleration`` when it exists; until then this
private fallback with the same behaviour: ``np.gradient``, then a zero-phase 3rd-order
low-pass Butterworth filter (10 Hz), then ``np.gradient`` of the filtered velocity.
"""

from __future__ import annotations

import numpy as np

__all__ = ["velocity_acceleration"]


def _fallback(t: np.ndarray, theta: np.ndarray, *, cutoff: float = 10.0, order: int = 3):
    from scipy.signal import butter, sosfiltfilt

    t = np.asarray(t, float)
    theta = np.asarray(theta, float)
    omega_raw = np.gradient(theta, t)
    rate = 1.0 / float(np.median(np.diff(t)))
    if cutoff is None or cutoff >= 0.5 * rate:
        omega = omega_raw
    else:
        sos = butter(order, cutoff, btype="low", fs=rate, output="sos")
        omega = sosfiltfilt(sos, omega_raw)
    return omega, np.gradient(omega, t)


def velocity_acceleration(t, theta, *, cutoff: float = 10.0, order: int = 3):
    """(ω, α) from (t, θ): see the module docstring."""
    try:
        from ..signal.differentiate import velocity_acceleration as shared
    except ImportError:
        return _fallback(t, theta, cutoff=cutoff, order=order)
    return shared(t, theta, cutoff=cutoff, order=order)
