"""Instantaneous decay rates of the harmonics (Extended Data Figs. 2 and 4).

The instantaneous decay rate of a component is the rate of decay of its energy,

    γ_i(t) = −d/dt ln ⟨θ'_i⟩²(t),

positive while it loses energy and **negative while it gains energy** (the 2nd harmonic
of Case 3 early on: never clipped). The mean decay rate after the storage time is the
time average of γ over [Δt, t_end], i.e. exactly
(ln ⟨θ'⟩²(Δt) − ln ⟨θ'⟩²(t_end)) / (t_end − Δt).

Smoothing: the peak-based envelope is an Akima spline through the maxima of |θ'_i|
(C¹, with curvature jumps at every maximum), so the raw logarithmic derivative
carries a ripple at the spacing of the maxima. γ is therefore the derivative of a
Gaussian-smoothed ln ⟨θ'_i⟩² (a derivative-of-Gaussian filter, standard deviation
``smoothing`` seconds, default 1 s ≈ the spacing of the maxima of |θ'| at 0.45 Hz),
computed separately on each stretch where the envelope is above ``floor`` × its
maximum (NaN elsewhere: ln of a vanishing envelope has no meaning). The filter is
linear and preserves a constant slope, so an exponential envelope e^{−λt/2} gives
γ = λ exactly away from the stretch ends.

References
----------
Mojahed, Tsakmakidis, Bergman, Vakakis, appendix A1, Extended Data Figs. 2 and 4;
docs/physics.md §3 (instantaneous decay rate, mean decay rate after the storage time).
A. Mojahed, L. A. Bergman, A. F. Vakakis (2021), MSSP 156, 107691.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._grid import check_grid

if TYPE_CHECKING:
    from .envelope import Envelope
    from .harmonics import HarmonicSeparation

__all__ = [
    "HarmonicDecay",
    "instantaneous_decay_rate",
    "mean_decay_rate",
    "energy_share",
    "component_envelopes",
    "harmonic_decay",
]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the True stretches of ``mask``."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=False))


def instantaneous_decay_rate(
    t: np.ndarray, envelope_values: np.ndarray, *, smoothing: float = 1.0, floor: float = 1e-3
) -> np.ndarray:
    """γ(t) = −d/dt ln ⟨θ'⟩² (1/s), smoothed; may be negative.

    Parameters
    ----------
    t : numpy.ndarray
        Uniform time grid (s).
    envelope_values : numpy.ndarray
        An envelope on ``t`` (≥ 0).
    smoothing : float
        Standard deviation (s) of the Gaussian applied to ln ⟨θ'⟩² before
        differentiating; 0 for the raw finite-difference derivative.
    floor : float
        γ is defined where the envelope exceeds ``floor`` × its maximum; NaN elsewhere.

    Returns
    -------
    gamma:
        Same shape as ``t``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 60.0, 1 / 60)
    >>> gamma = instantaneous_decay_rate(t, np.exp(-0.05 * t))  # ⟨θ'⟩² = e^{-0.1 t}
    >>> round(float(np.nanmedian(gamma)), 6)
    0.1

    References
    ----------
    Paper appendix A1, Extended Data Figs. 2 and 4.
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(envelope_values, dtype=float)
    if e.shape != t.shape:
        raise ValueError(f"t has shape {t.shape}, envelope has {e.shape}")
    dt = check_grid(t)
    out = np.full(t.shape, np.nan)
    peak = float(np.max(e)) if e.size else 0.0
    if not peak > 0:
        return out
    valid = e > floor * peak
    sigma = smoothing / dt
    if sigma > 0:
        from scipy.ndimage import gaussian_filter1d
    for i0, i1 in _runs(valid):
        if i1 - i0 < 3:
            continue
        y = np.log(e[i0:i1] ** 2)
        if sigma > 0:
            # mode="nearest" would bend the slope at the stretch ends; extend linearly
            pad = int(min(4 * sigma + 1, 10 * (i1 - i0)))
            k = min(i1 - i0 - 1, max(2, int(sigma)))
            s0 = (y[k] - y[0]) / k
            s1 = (y[-1] - y[-1 - k]) / k
            ext = np.concatenate(
                [y[0] - s0 * np.arange(pad, 0, -1), y, y[-1] + s1 * np.arange(1, pad + 1)]
            )
            dy = gaussian_filter1d(ext, sigma, order=1, mode="nearest")[pad:-pad] / dt
            # the truncated derivative-of-Gaussian kernel's response to a unit slope
            ramp = np.arange(8 * int(sigma) + 9, dtype=float)
            gain = gaussian_filter1d(ramp, sigma, order=1, mode="nearest")[ramp.size // 2]
            dy = dy / gain
        else:
            dy = np.gradient(y, dt)
        out[i0:i1] = -dy
    return out


def mean_decay_rate(
    t: np.ndarray,
    envelope_values: np.ndarray,
    storage_time: float,
    *,
    t_end: float | None = None,
    end_level: float = 1e-2,
) -> float:
    """Mean decay rate after the storage time (1/s).

    The time average of γ = −d/dt ln ⟨θ'⟩² over [Δt, t_end], i.e.
    (ln ⟨θ'⟩²(Δt) − ln ⟨θ'⟩²(t_end)) / (t_end − Δt): independent of any smoothing.

    Parameters
    ----------
    t, envelope_values : numpy.ndarray
        Uniform grid (s) and envelope on it.
    storage_time : float
        Δt (s from ``t[0]``), e.g. from :func:`tbexp.signal.storage.storage_time`.
    t_end : float or None
        End of the average (s). Default: where ⟨θ'⟩² first falls to ``end_level`` ×
        its maximum after Δt (the energy has dropped by 1/end_level; a linearly
        decaying envelope has an unbounded rate at its zero, so the average must stop
        before it). For an exponential envelope the result is λ whatever t_end.
    end_level : float
        Energy level ending the default average (1e-2: 4.6 energy e-folds).

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 200.0, 1 / 60)
    >>> round(mean_decay_rate(t, np.exp(-0.05 * t), 10.0), 6)  # ⟨θ'⟩² = e^{-0.1 t}
    0.1

    References
    ----------
    Paper appendix A1 (mean decay rate 0.24 1/s, Case 2; 0.18 1/s, Case 3).
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(envelope_values, dtype=float)
    t_abs = t[0] + storage_time
    e2 = e**2
    peak = e2.max()
    if t_end is None:
        after = np.nonzero((t > t_abs) & (e2 <= end_level * peak))[0]
        if after.size == 0:
            raise ValueError("the envelope never falls to end_level after the storage time")
        k = after[0]
        # linear crossing of e² between samples k-1 and k
        y0, y1 = e2[k - 1], e2[k]
        frac = (y0 - end_level * peak) / (y0 - y1) if y0 != y1 else 0.0
        t_end = t[k - 1] + frac * (t[k] - t[k - 1])
    if not t_end > t_abs:
        raise ValueError("t_end must lie after the storage time")
    def log_e2(tq: float) -> float:  # ln ⟨θ'⟩² linear between samples (exact for e^{-λt})
        k = int(np.clip(np.searchsorted(t, tq), 1, t.size - 1))
        a, b = e2[k - 1], e2[k]
        if a <= 0 or b <= 0:
            return float(np.log(np.interp(tq, t, e2)))
        w = (tq - t[k - 1]) / (t[k] - t[k - 1])
        return float((1 - w) * np.log(a) + w * np.log(b))

    l0 = log_e2(t_abs)
    l1 = log_e2(t_end)
    return float((l0 - l1) / (t_end - t_abs))


def energy_share(envelopes: np.ndarray) -> np.ndarray:
    """Share of each harmonic in the energy over time: ⟨θ'_i⟩² / Σ_k ⟨θ'_k⟩².

    Parameters
    ----------
    envelopes : numpy.ndarray
        (n_components, n) envelopes on a common grid.

    Returns
    -------
    share:
        Same shape; columns sum to 1 where any envelope is non-zero, NaN elsewhere.

    Examples
    --------
    >>> import numpy as np
    >>> energy_share(np.array([[2.0, 2.0], [1.0, 1.0]]))[:, 0].round(3)  # ⟨θ'_i⟩² / Σ⟨θ'_j⟩²
    array([0.8, 0.2])
    """
    e2 = np.asarray(envelopes, dtype=float) ** 2
    tot = e2.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(tot > 0, e2 / tot, np.nan)


def _default_envelope() -> Callable:
    from .envelope import envelope  # the shared ⟨θ'⟩ rule (docs/physics.md §3)

    return envelope


def component_envelopes(
    t: np.ndarray,
    components: np.ndarray,
    orders: tuple[int, ...],
    *,
    full_peak: float,
    min_separation: float = 0.75,
    min_height: float = 0.01,
    envelope_fn: Callable | None = None,
) -> list:
    """⟨θ'_i⟩ of each component with the paper's envelope rule, rescaled per harmonic.

    The maxima of |θ'_i| are 1/(2 i f₁) apart, so the separation threshold is
    ``min_separation / i``; the height threshold is ``min_height`` relative to the
    full signal's peak ``full_peak`` times the component's own peak (the same relative
    threshold as the full envelope's). A component with too few maxima gets ``None``.

    Parameters
    ----------
    t, components, orders : numpy.ndarray, numpy.ndarray, tuple of int
        Time grid, (n_h, n) components θ'_i and their orders.
    full_peak : float
        max |θ'| of the full signal (rad/s).
    min_separation, min_height : float
        The full-signal thresholds (paper: 0.75 s, 0.01 rad/s).
    envelope_fn : Callable or None
        ``envelope(t, omega, min_separation=, min_height=)`` returning an object with
        ``.t`` and ``.values``; default :func:`tbexp.signal.envelope.envelope`.

    Returns
    -------
    list of Envelope (or ``None``)
    """
    env = envelope_fn or _default_envelope()
    out = []
    for order, c in zip(orders, components, strict=False):
        h = min_height * float(np.max(np.abs(c))) / full_peak
        try:
            out.append(env(t, c, min_separation=min_separation / order, min_height=h))
        except ValueError:
            out.append(None)
    return out


def _on_grid(n: int, env: Envelope | None) -> np.ndarray:
    v = np.zeros(n)
    if env is not None:
        m = min(n, len(env.values))
        v[:m] = env.values[:m]
    return v


@dataclass(frozen=True, eq=False)
class HarmonicDecay:
    """Envelopes, instantaneous decay rates and energy shares of θ' and its harmonics.

    Everything needed by Extended Data Figs. 2 and 4.

    Attributes
    ----------
    t : numpy.ndarray
        Common time grid (s): the longest envelope grid (the record's, extended if an
        envelope reaches zero after the record's end).
    envelope : numpy.ndarray
        ⟨θ'⟩ of the full signal on ``t``.
    component_envelopes : numpy.ndarray
        (n_h, n) ⟨θ'_i⟩ on ``t`` (zeros for a component without an envelope).
    orders : tuple[int, ...]
        Harmonic orders.
    rate : numpy.ndarray
        γ of the full signal (1/s), NaN where undefined.
    component_rates : numpy.ndarray
        (n_h, n) γ_i (1/s); negative where a harmonic gains energy.
    storage_time : float
        Δt of the full signal (s).
    mean_rate : float
        Mean decay rate of the full signal after Δt (1/s).
    component_mean_rates : numpy.ndarray
        Mean γ_i after Δt (same interval as ``mean_rate``), NaN if undefined.
    mean_interval : tuple[float, float]
        (Δt, t_end) of the averages (s from t[0]).
    share : numpy.ndarray
        (n_h, n) energy share of each harmonic among the separated ones.
    smoothing : float
        Gaussian standard deviation used for γ (s).
    """

    t: np.ndarray
    envelope: np.ndarray
    component_envelopes: np.ndarray
    orders: tuple[int, ...]
    rate: np.ndarray
    component_rates: np.ndarray
    storage_time: float
    mean_rate: float
    component_mean_rates: np.ndarray
    mean_interval: tuple[float, float]
    share: np.ndarray
    smoothing: float


def harmonic_decay(
    separation: HarmonicSeparation,
    *,
    smoothing: float = 1.0,
    floor: float = 1e-3,
    end_level: float = 1e-2,
    min_separation: float = 0.75,
    min_height: float = 0.01,
    envelope_fn: Callable | None = None,
    storage_time_fn: Callable | None = None,
) -> HarmonicDecay:
    """Instantaneous and mean decay rates of θ' and of each separated harmonic.

    Parameters
    ----------
    separation : HarmonicSeparation
        A :class:`tbexp.signal.harmonics.HarmonicSeparation`.
    smoothing, floor : float
        See :func:`instantaneous_decay_rate`.
    end_level : float
        See :func:`mean_decay_rate`.
    min_separation, min_height, envelope_fn : float, float, callable or None
        Envelope rule (see :func:`component_envelopes`).
    storage_time_fn : Callable or None
        ``storage_time(t, values)``; default :func:`tbexp.signal.storage.storage_time`.

    Returns
    -------
    HarmonicDecay

    Examples
    --------
    >>> import tbexp
    >>> from tbexp.signal import separate_harmonics
    >>> rec = tbexp.simulate("case2", 11.2, duration=30.0, rate=60.0)
    >>> dec = harmonic_decay(separate_harmonics(rec.t, rec.omega))
    >>> dec.orders[0], dec.component_envelopes.shape[1] == dec.envelope.size
    (1, True)

    References
    ----------
    Paper appendix A1, Extended Data Figs. 2 and 4; docs/physics.md §3.
    """
    env_fn = envelope_fn or _default_envelope()
    if storage_time_fn is None:
        from .storage import storage_time

        storage_time_fn = storage_time
    t, x = separation.t, separation.signal
    full = env_fn(t, x, min_separation=min_separation, min_height=min_height)
    comps = component_envelopes(
        t,
        separation.components,
        separation.orders,
        full_peak=float(np.max(np.abs(x))),
        min_separation=min_separation,
        min_height=min_height,
        envelope_fn=env_fn,
    )
    n = max([len(full.values)] + [len(c.values) for c in comps if c is not None])
    dt = check_grid(t)
    grid = t[0] + dt * np.arange(n)
    e = _on_grid(n, full)
    ce = np.array([_on_grid(n, c) for c in comps])
    dtime = float(storage_time_fn(grid, e))
    mean = mean_decay_rate(grid, e, dtime, end_level=end_level)
    # the end of the full signal's average, reused for the components
    e2 = e**2
    after = np.nonzero((grid > grid[0] + dtime) & (e2 <= end_level * e2.max()))[0]
    k = after[0]
    y0, y1 = e2[k - 1], e2[k]
    t_end = grid[k - 1] + (y0 - end_level * e2.max()) / (y0 - y1) * dt
    cm = []
    for c in ce:
        try:
            ok = np.interp([grid[0] + dtime, t_end], grid, c) > 0
            cm.append(mean_decay_rate(grid, c, dtime, t_end=t_end) if ok.all() else math.nan)
        except ValueError:
            cm.append(math.nan)
    return HarmonicDecay(
        t=grid,
        envelope=e,
        component_envelopes=ce,
        orders=tuple(separation.orders),
        rate=instantaneous_decay_rate(grid, e, smoothing=smoothing, floor=floor),
        component_rates=np.array(
            [instantaneous_decay_rate(grid, c, smoothing=smoothing, floor=floor) for c in ce]
        ),
        storage_time=dtime,
        mean_rate=mean,
        component_mean_rates=np.array(cm),
        mean_interval=(dtime, float(t_end - grid[0])),
        share=energy_share(ce),
        smoothing=float(smoothing),
    )
