"""The time-bandwidth product Δt·Δω (raw and normalised) and the whole T-B analysis."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .bandwidth import rms_bandwidth
from .envelope import Envelope, envelope
from .storage import storage_time

__all__ = ["PAPER_NORMALIZATION", "TBProduct", "TBResult", "tb_product", "time_bandwidth"]

#: The paper's normalisation factor (appendix A4): Case 1 tends to 1 at low energy. The
#: friction-dominated limit (envelope 1 − t/T) gives exactly 4√(14/11)(1 − e^{-1/2}) ≈ 1.77557.
PAPER_NORMALIZATION = 1.75


@dataclass(frozen=True)
class TBProduct:
    """A time-bandwidth product.

    Attributes
    ----------
    raw : float
        Δt·Δω (dimensionless).
    normalized : float
        Δt·Δω / normalization (the paper's plotted value).
    normalization : float
        The factor used (1.75 in the paper).
    """

    raw: float
    normalized: float
    normalization: float


@dataclass(frozen=True, eq=False)
class TBResult:
    """The T-B analysis of one free response.

    Attributes
    ----------
    bandwidth : float
        RMS bandwidth Δω (rad/s), eq. (2).
    storage_time : float
        Storage time Δt (s): ⟨θ'⟩² falls to 1/e of its maximum.
    tb_product, tb_product_normalized : float
        Δt·Δω and Δt·Δω / normalization.
    normalization : float
        The normalisation factor (1.75).
    envelope : Envelope
        The :class:`~tbexp.signal.envelope.Envelope` the numbers come from.
    """

    bandwidth: float
    storage_time: float
    tb_product: float
    tb_product_normalized: float
    normalization: float
    envelope: Envelope

    def as_dict(self) -> dict[str, float]:
        """The scalar results (for logging)."""
        return {
            "bandwidth": self.bandwidth,
            "storage_time": self.storage_time,
            "tb_product": self.tb_product,
            "tb_product_normalized": self.tb_product_normalized,
        }


def tb_product(storage_time: float, bandwidth: float, normalization: float = PAPER_NORMALIZATION) -> TBProduct:
    """Δt·Δω, raw and divided by ``normalization``.

    Parameters
    ----------
    storage_time : float
        Δt (s).
    bandwidth : float
        Δω (rad/s).
    normalization : float
        Divisor of the normalised product (paper appendix A4: 1.75).

    Returns
    -------
    TBProduct

    Examples
    --------
    >>> p = tb_product(20.0, 0.05)
    >>> round(p.raw, 12), round(p.normalized, 6)
    (1.0, 0.571429)

    References
    ----------
    Paper appendix A4 (normalisation by 1.75); docs/physics.md §3.
    """
    normalization = float(normalization)
    if not (np.isfinite(normalization) and normalization > 0):
        raise ValueError(f"normalization must be positive and finite, got {normalization!r}")
    raw = float(storage_time) * float(bandwidth)
    return TBProduct(raw=raw, normalized=raw / normalization, normalization=normalization)


def time_bandwidth(
    t: np.ndarray,
    omega: np.ndarray,
    *,
    normalization: float = PAPER_NORMALIZATION,
    method: str = "spectral",
    **envelope_options: Any,
) -> TBResult:
    """Envelope, bandwidth, storage time and T-B product of a velocity record.

    Parameters
    ----------
    t, omega : numpy.ndarray
        Uniform time grid (s), starting at the release, and θ' (rad/s).
    normalization : float
        Divisor of the normalised product (1.75).
    method : str
        Bandwidth evaluation, ``"spectral"`` (default), ``"autocorrelation"`` or ``"fft"``
        (the same number to rounding, see :func:`~tbexp.signal.bandwidth.rms_bandwidth`).
    **envelope_options : Any
        Passed to :func:`~tbexp.signal.envelope.envelope` (``min_separation``,
        ``min_height``, ``left``, ``refine``).

    Returns
    -------
    TBResult

    Examples
    --------
    >>> import tbexp
    >>> rec = tbexp.simulate("case1", 6.0, duration=120.0)
    >>> res = time_bandwidth(rec.t, rec.omega)
    >>> round(res.tb_product_normalized, 3)
    0.971

    References
    ----------
    Paper eq. (2), appendices A3–A4; docs/physics.md §3.
    """
    env = envelope(t, omega, **envelope_options)
    bw = rms_bandwidth(env, method=method)
    st = storage_time(env)
    prod = tb_product(st, bw, normalization)
    return TBResult(
        bandwidth=bw,
        storage_time=st,
        tb_product=prod.raw,
        tb_product_normalized=prod.normalized,
        normalization=prod.normalization,
        envelope=env,
    )
