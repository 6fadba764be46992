"""Angular velocity and acceleration from a sampled angle (paper appendix A3)."""

from __future__ import annotations

import numpy as np

from ._grid import check_grid

__all__ = ["velocity_acceleration"]


def velocity_acceleration(
    t: np.ndarray, theta: np.ndarray, *, cutoff: float = 10.0, order: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """θ' and θ'' of a measured angle, as the paper's appendix A3.

    θ is differentiated (``numpy.gradient``, second-order central differences, second-order
    one-sided at the ends) and low-pass filtered by a Butterworth filter of ``order`` with
    ``cutoff`` Hz applied forward and backward (zero phase, ``scipy.signal.sosfiltfilt``; the
    effective order doubles); the filtered velocity is differentiated again for the
    acceleration. The filter is applied to θ before the differentiation: both operators are
    linear and time-invariant, so the result is the paper's in the interior, while at the
    record's ends the filter's odd extension of the smooth angle avoids the large transient
    that the noisy one-sided end derivative produces.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform time grid (s).
    theta : numpy.ndarray
        Angle (rad).
    cutoff : float
        Low-pass cut-off (Hz), 10 in the paper; must be below the Nyquist frequency.
    order : int
        Butterworth order (3 in the paper).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        θ' (rad/s) and θ'' (rad/s²) on ``t``.

    Raises
    ------
    ValueError
        Non-uniform or too short grid, shape mismatch, non-finite values, cutoff not in
        (0, Nyquist), order < 1.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 20.0, 1 / 240)
    >>> omega, alpha = velocity_acceleration(t, np.sin(2.0 * t), cutoff=5.0)
    >>> bool(np.max(np.abs(omega[480:-480] - 2.0 * np.cos(2.0 * t[480:-480]))) < 1e-3)
    True

    References
    ----------
    Paper appendix A3.
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if t.ndim != 1 or theta.shape != t.shape:
        raise ValueError(f"t and theta must be 1-D of the same length, got {t.shape}, {theta.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(theta))):
        raise ValueError("t or theta contains non-finite values")
    order = int(order)
    if order < 1:
        raise ValueError(f"order must be at least 1, got {order}")
    dt = check_grid(t)
    nyquist = 0.5 / dt
    if not (0 < cutoff < nyquist):
        raise ValueError(f"cutoff {cutoff!r} Hz must lie in (0, Nyquist = {nyquist:g} Hz)")
    from scipy.signal import butter, sosfiltfilt  # lazy: scipy.signal is slow to import

    sos = butter(order, cutoff, btype="low", fs=1.0 / dt, output="sos")
    # sosfiltfilt's default odd-extension pad length: 3 * (2 * len(sos) + 1 - ...)
    padlen = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    if t.size <= padlen:
        raise ValueError(
            f"record too short for the zero-phase filter: {t.size} samples, more than "
            f"{padlen} needed"
        )
    # Differentiation and the (linear, time-invariant) filter commute in the interior; the
    # angle is filtered first because its odd extension at the record's ends is a far
    # better continuation than that of the noisy one-sided derivative there (the end
    # transient is ~14x smaller at 0.005 deg noise: it otherwise creates spurious maxima).
    omega = np.gradient(sosfiltfilt(sos, theta), dt, edge_order=2)
    alpha = np.gradient(omega, dt, edge_order=2)
    return omega, alpha
