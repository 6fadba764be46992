"""The one uniform-grid check of every ``tbexp.signal`` function that takes a time grid."""

from __future__ import annotations

import numpy as np

__all__ = ["check_grid"]


def check_grid(t: np.ndarray, *, min_samples: int = 3) -> float:
    """The step of a uniform, increasing, finite 1-D time grid; ValueError otherwise.

    A grid is uniform when every step lies within 1e-6 relative (plus 1e-12 s) of the mean
    step: video timestamps rounded to microseconds pass, dropped frames do not.

    Parameters
    ----------
    t : numpy.ndarray
        The time grid (s).
    min_samples : int
        Fewest samples accepted.

    Returns
    -------
    float
        The mean step (s).

    Examples
    --------
    >>> import numpy as np
    >>> check_grid(np.arange(5) / 240.0) == 1 / 240.0
    True
    >>> check_grid(np.array([0.0, 0.1, 0.3]))
    Traceback (most recent call last):
    ...
    ValueError: t must be a uniform increasing grid (steps 0.1 … 0.2 s)
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be one-dimensional, got shape {t.shape}")
    if t.size < min_samples:
        raise ValueError(f"record too short: {t.size} samples, at least {min_samples} needed")
    if not np.all(np.isfinite(t)):
        raise ValueError("t contains non-finite values")
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > 1e-6 * dt + 1e-12:
        raise ValueError(
            f"t must be a uniform increasing grid (steps {steps.min():.6g} … {steps.max():.6g} s)"
        )
    return dt
