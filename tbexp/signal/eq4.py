"""Eq. (4): the bandwidth of θ' split into harmonic and interaction terms.

With ⟨θ'⟩ ≈ Σ α_i ⟨θ'_i⟩ (eq. 3) and the envelope spectra Θ' = F{⟨θ'⟩},
Θ'_i = F{⟨θ'_i⟩},

    Δω² = Σ α_i⁴ E_i² Δω_i² / E_0²  +  4 ∫ ω² (|Θ'|⁴ − Σ α_i⁴ |Θ'_i|⁴) dω / E_0²,

E_0² = ∫|Θ'|⁴ dω, E_i² = ∫|Θ'_i|⁴ dω, Δω_i² = 4 ∫ω²|Θ'_i|⁴ dω / E_i². The two terms add
up to Δω² = 4 ∫ω²|Θ'|⁴ dω / E_0² (eq. 2) identically.

The integrals are those of :func:`~tbexp.signal.bandwidth.rms_bandwidth_moments`: exact,
in closed form, for the piecewise-linear interpolant of each envelope on its support (the
function eq. (2) is evaluated on), so the Δω of eq. (4) is the Δω of
:func:`~tbexp.signal.bandwidth.rms_bandwidth` to rounding.

References
----------
Mojahed, Tsakmakidis, Bergman, Vakakis, eqs. (2)–(4), appendix A1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bandwidth import rms_bandwidth_moments

__all__ = ["Eq4Terms", "fit_alphas", "spectral_moments", "eq4_terms"]


def fit_alphas(envelope_values: np.ndarray, component_envelopes: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares α_i of eq. (3): ⟨θ'⟩ ≈ Σ α_i ⟨θ'_i⟩.

    Parameters
    ----------
    envelope_values : numpy.ndarray
        ⟨θ'⟩, shape (n,).
    component_envelopes : numpy.ndarray
        ⟨θ'_i⟩, shape (n_h, n), same grid.

    Returns
    -------
    (alphas, relative_residual):
        α (n_h,) and ‖⟨θ'⟩ − Σ α_i ⟨θ'_i⟩‖ / ‖⟨θ'⟩‖.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1000) / 240.0
    >>> a, b = np.exp(-t), np.exp(-3 * t)
    >>> alphas, residual = fit_alphas(0.8 * a + 1.3 * b, np.array([a, b]))
    >>> alphas.round(6), bool(residual < 1e-12)
    (array([0.8, 1.3]), True)

    References
    ----------
    Paper eq. (3).
    """
    y = np.asarray(envelope_values, dtype=float)
    A = np.atleast_2d(np.asarray(component_envelopes, dtype=float))
    alphas, *_ = np.linalg.lstsq(A.T, y, rcond=None)
    res = float(np.linalg.norm(y - alphas @ A) / np.linalg.norm(y))
    return alphas, res


def spectral_moments(x: np.ndarray, dt: float) -> tuple[float, float]:
    """(∫|X(ω)|⁴ dω, ∫ ω²|X(ω)|⁴ dω) of X = F{x}, over the whole real line, exactly.

    x stands for its piecewise-linear interpolant on its support, zero outside (as in
    :func:`~tbexp.signal.bandwidth.rms_bandwidth`); by Parseval these are 2π times
    :func:`~tbexp.signal.bandwidth.rms_bandwidth_moments`. An identically zero x gives (0, 0).

    Parameters
    ----------
    x : numpy.ndarray
        Samples on a uniform grid.
    dt : float
        Step (s).

    Returns
    -------
    (float, float)
        In units of [x]⁴ s³ and [x]⁴ s.

    Examples
    --------
    >>> import numpy as np
    >>> dt = 1 / 240
    >>> x = np.exp(-0.1 * np.arange(0.0, 300.0, dt))  # e^{-λt/2}, λ = 0.2
    >>> m0, m2 = spectral_moments(x, dt)
    >>> round(float(2 * np.sqrt(m2 / m0)), 6)  # Δω = λ
    0.2
    """
    x = np.asarray(x, dtype=float)
    if not np.any(x):
        return 0.0, 0.0
    g0, g1 = rms_bandwidth_moments(x, dt)
    return float(2.0 * np.pi * g0), float(2.0 * np.pi * g1)


@dataclass(frozen=True)
class Eq4Terms:
    """The terms of eq. (4) for one record.

    Attributes
    ----------
    orders : tuple[int, ...]
        Harmonic orders i.
    alphas : numpy.ndarray
        α_i of eq. (3) (least squares unless given).
    fit_residual : float
        ‖⟨θ'⟩ − Σ α_i⟨θ'_i⟩‖ / ‖⟨θ'⟩‖.
    E0_sq : float
        E_0² = ∫|Θ'|⁴ dω.
    Ei_sq : numpy.ndarray
        E_i² = ∫|Θ'_i|⁴ dω.
    bandwidth_i_sq : numpy.ndarray
        Δω_i² = 4∫ω²|Θ'_i|⁴ dω / E_i² ((rad/s)²).
    harmonic_term : float
        Σ α_i⁴ E_i² Δω_i² / E_0².
    interaction_term : float
        4∫ω²(|Θ'|⁴ − Σα_i⁴|Θ'_i|⁴) dω / E_0² (the paper's formula).
    bandwidth_sq : float
        Δω² = 4∫ω²|Θ'|⁴ dω / E_0² from the same integrals (= ``rms_bandwidth``²).
    """

    orders: tuple[int, ...]
    alphas: np.ndarray
    fit_residual: float
    E0_sq: float
    Ei_sq: np.ndarray
    bandwidth_i_sq: np.ndarray
    harmonic_term: float
    interaction_term: float
    bandwidth_sq: float

    @property
    def bandwidth(self) -> float:
        """Δω (rad/s)."""
        return float(np.sqrt(self.bandwidth_sq))

    @property
    def closure(self) -> float:
        """|harmonic + interaction − Δω²| / Δω² (0 up to rounding)."""
        return abs(self.harmonic_term + self.interaction_term - self.bandwidth_sq) / self.bandwidth_sq


def eq4_terms(
    envelope_values: np.ndarray,
    component_envelopes: np.ndarray,
    dt: float,
    *,
    orders: tuple[int, ...] | None = None,
    alphas: np.ndarray | None = None,
) -> Eq4Terms:
    """Harmonic and interaction terms of eq. (4).

    Parameters
    ----------
    envelope_values : numpy.ndarray
        ⟨θ'⟩ on a uniform grid starting at the release, zero outside its support.
    component_envelopes : numpy.ndarray
        ⟨θ'_i⟩ (n_h, n) on the same grid (e.g. ``HarmonicDecay.component_envelopes``).
    dt : float
        Step (s).
    orders : tuple[int, ...] or None
        Harmonic orders (default 1..n_h).
    alphas : numpy.ndarray or None
        α_i; default the least-squares fit of eq. (3).

    Returns
    -------
    Eq4Terms

    Examples
    --------
    >>> import numpy as np
    >>> e = np.exp(-0.1 * np.arange(0.0, 60.0, 1 / 240))
    >>> q = eq4_terms(e, e[None, :], 1 / 240)
    >>> bool(abs(q.harmonic_term / q.bandwidth_sq - 1) < 1e-12), bool(q.closure < 1e-12)
    (True, True)

    References
    ----------
    Paper eqs. (2)–(4).
    """
    e = np.asarray(envelope_values, dtype=float)
    C = np.atleast_2d(np.asarray(component_envelopes, dtype=float))
    if C.shape[1] != e.size:
        raise ValueError(f"components have {C.shape[1]} samples, the envelope {e.size}")
    if orders is None:
        orders = tuple(range(1, C.shape[0] + 1))
    if alphas is None:
        alphas, res = fit_alphas(e, C)
    else:
        alphas = np.asarray(alphas, dtype=float)
        res = float(np.linalg.norm(e - alphas @ C) / np.linalg.norm(e))
    m0, m2 = spectral_moments(e, dt)
    mi = np.array([spectral_moments(c, dt) for c in C])
    Ei_sq, Mi = mi[:, 0], mi[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        bw_i_sq = np.where(Ei_sq > 0, 4.0 * Mi / Ei_sq, np.nan)
    a4 = alphas**4
    harmonic = float(np.sum(a4 * 4.0 * Mi) / m0)  # = Σ α⁴ E_i² Δω_i² / E_0²
    interaction = float(4.0 * (m2 - np.sum(a4 * Mi)) / m0)
    return Eq4Terms(
        orders=tuple(orders),
        alphas=alphas,
        fit_residual=res,
        E0_sq=m0,
        Ei_sq=Ei_sq,
        bandwidth_i_sq=bw_i_sq,
        harmonic_term=harmonic,
        interaction_term=interaction,
        bandwidth_sq=float(4.0 * m2 / m0),
    )
