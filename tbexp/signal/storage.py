"""Storage time (decay-time constant) Δt of an envelope (docs/physics.md §3, paper Fig. 1c)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .envelope import Envelope

__all__ = ["storage_time"]


def storage_time(t: ArrayLike | Envelope, envelope: ArrayLike | Envelope | None = None) -> float:
    """The storage time Δt: when the squared envelope first falls to 1/e of its maximum.

    Between samples the envelope is taken as linear (the same piecewise-linear function
    :func:`~tbexp.signal.bandwidth.rms_bandwidth` integrates), so the crossing of
    ⟨θ'⟩ = max ⟨θ'⟩ · e^{-1/2} is solved exactly on that function: ⟨θ'⟩² = max²/e.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform or not, increasing time grid (s) starting at the release (Δt is measured
        from ``t[0]``); or an :class:`~tbexp.signal.envelope.Envelope`, whose own grid and
        values are used (then ``envelope`` is omitted).
    envelope : numpy.ndarray or Envelope
        ⟨θ'⟩ on ``t`` (any unit).

    Returns
    -------
    float
        Δt in the unit of ``t`` (s), measured from ``t[0]``.

    Raises
    ------
    ValueError
        Shape mismatch, an identically zero or negative envelope, or an envelope that never
        falls to 1/e of its maximum within the samples.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 200.0, 1 / 240)
    >>> round(storage_time(t, np.exp(-0.05 * t / 2)), 4)  # Δt = 1/λ for e^{-λt/2}
    20.0

    References
    ----------
    Mojahed, Tsakmakidis, Bergman, Vakakis, Fig. 1c and eq. (1) (Δt = 1/λ for the envelope
    e^{-λt/2}); docs/physics.md §3.
    """
    from .envelope import Envelope

    if isinstance(t, Envelope):
        if envelope is not None:
            raise TypeError("storage_time(Envelope) takes no second argument")
        envelope, t = t.values, t.t
    elif isinstance(envelope, Envelope):
        envelope = envelope.values[: len(np.asarray(t))]
    t = np.asarray(t, dtype=float)
    x = np.asarray(envelope, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"t has shape {t.shape}, envelope has {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("envelope contains non-finite values")
    if np.any(x < 0):
        raise ValueError("envelope has negative values")
    i_max = int(np.argmax(x))
    peak = x[i_max]
    if not peak > 0:
        raise ValueError("envelope is identically zero: the storage time is undefined")
    level = peak * np.exp(-0.5)  # ⟨θ'⟩² = max² / e
    below = np.flatnonzero(x[i_max:] <= level)
    if below.size == 0:
        raise ValueError(
            f"envelope never falls to 1/e of its maximum squared within the samples "
            f"(last value {x[-1]!r}, maximum {peak!r}): extend the record"
        )
    k = i_max + int(below[0])  # first sample at or below the level; x[k-1] > level
    if x[k] == level:
        return float(t[k] - t[0])
    frac = (x[k - 1] - level) / (x[k - 1] - x[k])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]) - t[0])
