"""The velocity envelope ⟨θ'⟩ of a free response (paper appendix A3, docs/physics.md §3).

Local maxima of |θ'(t)| at least ``min_separation`` apart and at least ``min_height`` high,
an Akima spline through them (C¹, no overshoot), extrapolated to the release (t = 0, the
first sample) on the left and on the right until it reaches zero; zero outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from scipy.interpolate import PPoly

from ._grid import check_grid

__all__ = ["Envelope", "envelope", "velocity_maxima"]

_LEFT_RULES = ("spline", "hold", "linear")


@dataclass(frozen=True, eq=False)
class Envelope:
    """The envelope of |θ'| on a uniform time grid covering its whole support.

    Attributes
    ----------
    t : numpy.ndarray
        Uniform time grid (s). It starts at the record's first sample (the release, the
        left end of the support) and is the record's grid, *extended* past the record's
        end when the envelope reaches zero only after it (``extended`` is then True), so
        that the whole support ``[t[0], t_end]`` is sampled and the bandwidth integral
        covers it. ``t[:n_record]`` is the record's own grid.
    values : numpy.ndarray
        ⟨θ'⟩ on ``t`` (rad/s): zero after ``t_end``. Positive on ``[t[0], t_end)``.
    peak_times, peak_values : numpy.ndarray
        The maxima of |θ'| the spline goes through (s, rad/s), sub-sample refined if asked.
    t_end : float
        Where the right extrapolation reaches zero (s).
    left : str
        The left-edge rule used: ``"spline"`` (the first cubic's own polynomial, the
        paper's), ``"hold"`` (constant first maximum) or ``"linear"`` (line through the
        first two maxima).
    right : str
        The right-edge rule that applied: ``"spline"`` (the last cubic reaches zero while
        decreasing) or ``"linear"`` (the last cubic turns upward first: the straight line
        through the last two maxima; or, if those do not decrease, through the largest
        maximum and the last one).
    n_record : int
        Number of samples of the record (``len(t)`` of the input).
    n_ignored : int
        Maxima left out after the oscillation ended (see ``max_gap`` of :func:`envelope`).
    """

    t: np.ndarray
    values: np.ndarray
    peak_times: np.ndarray
    peak_values: np.ndarray
    t_end: float
    left: str
    right: str
    n_record: int
    n_ignored: int = 0

    @property
    def dt(self) -> float:
        """Sampling interval (s)."""
        return float(self.t[1] - self.t[0])

    @property
    def extended(self) -> bool:
        """True when the grid was extended past the record so the envelope reaches zero."""
        return len(self.t) > self.n_record

    @property
    def on_record(self) -> np.ndarray:
        """The envelope on the record's own grid (``values[:n_record]``)."""
        return self.values[: self.n_record]

    @property
    def squared(self) -> np.ndarray:
        """⟨θ'⟩², proportional to the energy (paper Fig. 1c)."""
        return self.values**2


def _first_gap(gaps: np.ndarray, factor: float) -> int | None:
    """The first k ≥ 1 with gaps[k] > factor · median(gaps[:k]), else None.

    The running median of the gaps before k is kept in two heaps (the lower half as a
    max-heap, the upper half as a min-heap): O(n log n) for n gaps, the same numbers as
    ``np.median`` (the mean of the two middle values for an even count).
    """
    import heapq

    low: list[float] = []  # max-heap of the lower half (negated)
    high: list[float] = []  # min-heap of the upper half
    for k in range(1, gaps.size):
        g = float(gaps[k - 1])
        if low and g > -low[0]:
            heapq.heappush(high, g)
        else:
            heapq.heappush(low, -g)
        if len(low) > len(high) + 1:
            heapq.heappush(high, -heapq.heappop(low))
        elif len(high) > len(low):
            heapq.heappush(low, -heapq.heappop(high))
        median = -low[0] if len(low) > len(high) else 0.5 * (-low[0] + high[0])
        if gaps[k] > factor * median:
            return k
    return None


def _decreasing_zero(c: tuple[float, float, float, float], s: float) -> float | None:
    """The first zero after ``s`` of the cubic ``c`` (highest power first, positive at
    ``s``), if the cubic keeps decreasing from ``s`` until it; else None.

    Decreasing at ``s`` and up to its first turning point u after ``s`` (the derivative's
    roots, in closed form), the cubic has its first zero before u exactly when it is ≤ 0
    at u; without a turning point it decreases to −∞. The zero is then found by Newton's
    method inside the bracket (bisection where a step would leave it).
    """
    a, b, cc, d = c

    def f(x: float) -> float:
        return ((a * x + b) * x + cc) * x + d

    def df(x: float) -> float:
        return (3.0 * a * x + 2.0 * b) * x + cc

    if not df(s) < 0 or not f(s) > 0:
        return None
    turns = [r.real for r in _quadratic_roots(3.0 * a, 2.0 * b, cc)
             if abs(r.imag) <= 1e-9 * (1 + abs(r)) and r.real > s]
    if turns:
        hi = min(turns)
        if f(hi) > 0:
            return None  # it turns upward before reaching zero
    else:
        step = max(1.0, abs(s))
        hi = s + step
        while f(hi) > 0:  # decreasing without a turn: it reaches −∞
            step *= 2.0
            hi = s + step
    lo, x = s, hi
    for _ in range(200):
        fx = f(x)
        if fx == 0.0:
            return x
        if fx > 0:
            lo = x
        else:
            hi = x
        slope = df(x)
        nxt = x - fx / slope if slope < 0 else 0.5 * (lo + hi)
        if not lo < nxt < hi:
            nxt = 0.5 * (lo + hi)
        if abs(nxt - x) <= 1e-15 * (1.0 + abs(x)):
            return nxt
        x = nxt
    return x


def _quadratic_roots(a: float, b: float, c: float) -> list[complex]:
    """The roots of a x² + b x + c (``np.roots``'s: leading zeros dropped), without cancellation."""
    if a == 0.0:
        return [] if b == 0.0 else [complex(-c / b)]
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        re, im = -b / (2.0 * a), math.sqrt(-disc) / (2.0 * abs(a))
        return [complex(re, im), complex(re, -im)]
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    if q == 0.0:  # b = c = 0: a double root at zero
        return [0j, 0j]
    return [complex(q / a), complex(c / q)]


def _akima(x: np.ndarray, y: np.ndarray) -> PPoly:
    """``scipy.interpolate.Akima1DInterpolator(x, y, extrapolate=True)`` for 1-D ``y``, ≥ 3 points.

    The same slopes and Hermite coefficients, operation for operation, handed to
    ``PPoly.construct_fast``: scipy's constructor validates its input twice on the way,
    a fixed cost that dominated the envelope of a short record.
    """
    from scipy.interpolate import PPoly

    dx = np.diff(x)
    m = np.empty(x.size + 3)
    m[2:-2] = np.diff(y) / dx
    m[1] = 2.0 * m[2] - m[3]
    m[0] = 2.0 * m[1] - m[2]
    m[-2] = 2.0 * m[-3] - m[-4]
    m[-1] = 2.0 * m[-2] - m[-3]
    t = 0.5 * (m[3:] + m[:-3])  # the slope where the Akima weights are undefined
    dm = np.abs(np.diff(m))
    f1, f2 = dm[2:], dm[:-2]
    f12 = f1 + f2
    ind = np.nonzero(f12 > 1e-9 * np.max(f12))[0]
    t[ind] = m[ind + 1] + (f2[ind] / f12[ind]) * (m[ind + 2] - m[ind + 1])
    slope = np.diff(y) / dx
    tt = (t[:-1] + t[1:] - 2 * slope) / dx
    c = np.stack((tt / dx, (slope - t[:-1]) / dx - tt, t[:-1], y[:-1]))
    return PPoly.construct_fast(c, x, extrapolate=True)


def velocity_maxima(
    t: np.ndarray,
    omega: np.ndarray,
    *,
    min_separation: float = 0.75,
    min_height: float = 0.01,
    refine: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """The local maxima of |θ'| the envelope goes through.

    Parameters
    ----------
    t, omega : numpy.ndarray
        Uniform time grid (s) and angular velocity θ' (rad/s).
    min_separation : float
        Minimum distance between maxima (s); 0.75 s in the paper.
    min_height : float
        Minimum height of a maximum (rad/s); 0.01 rad/s in the paper.
    refine : bool
        Refine each maximum's time and height by the parabola through the three samples
        around it (sub-sample accuracy: at 240 Hz the sampled height of a 0.45 Hz cosine is
        low by up to 1.7e-5 relative, at 60 Hz by 2.8e-4; the time error is up to dt/2).
        A refinement that would move the maximum by more than half a sample (not a smooth
        maximum, e.g. a velocity jump) is not applied.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Times (s) and heights (rad/s) of the maxima, in time order.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 30.0, 1 / 240)
    >>> times, heights = velocity_maxima(t, np.exp(-0.05 * t) * np.cos(np.pi * t))
    >>> times[:3].round(3), bool(np.all(np.diff(heights) < 0))  # the decay moves them by −a/π²
    (array([0.995, 1.995, 2.995]), True)

    References
    ----------
    Paper appendix A3; docs/physics.md §3.
    """
    t, omega, dt = _check_input(t, omega)
    return _maxima(t, omega, dt, min_separation, min_height, refine)


def _check_input(t: ArrayLike, omega: ArrayLike) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t, dtype=float)
    omega = np.asarray(omega, dtype=float)
    if omega.shape != t.shape:
        raise ValueError(f"omega has shape {omega.shape}, t has {t.shape}")
    return t, omega, check_grid(t)


def _maxima(t: np.ndarray, omega: np.ndarray, dt: float, min_separation: float, min_height: float,
            refine: bool) -> tuple[np.ndarray, np.ndarray]:
    """:func:`velocity_maxima` on a checked grid of step ``dt``."""
    speed = np.abs(omega)
    distance = max(1, math.ceil(min_separation / dt - 1e-9))
    from scipy.signal import find_peaks  # lazy: scipy.signal is slow to import

    idx, _ = find_peaks(speed, height=min_height, distance=distance)
    times = t[idx].copy()
    heights = speed[idx].copy()
    if refine and idx.size:
        ym, y0, yp = speed[idx - 1], speed[idx], speed[idx + 1]
        curv = ym - 2.0 * y0 + yp
        ok = curv < 0
        delta = np.zeros_like(y0)
        delta[ok] = 0.5 * (ym[ok] - yp[ok]) / curv[ok]
        ok &= np.abs(delta) <= 0.5
        times[ok] += delta[ok] * dt
        heights[ok] = y0[ok] - 0.25 * (ym[ok] - yp[ok]) * delta[ok]
    return times, heights


def envelope(
    t: np.ndarray,
    omega: np.ndarray,
    *,
    min_separation: float = 0.75,
    min_height: float = 0.01,
    left: str = "spline",
    refine: bool = True,
    min_maxima: int = 3,
    max_gap: float | None = 4.0,
) -> Envelope:
    """The envelope ⟨θ'⟩ of the angular velocity (paper appendix A3).

    Local maxima of |θ'| (see :func:`velocity_maxima`) interpolated by an Akima spline
    (``scipy.interpolate.Akima1DInterpolator``), extended on the left to the release (the
    first sample, t = 0 for a record) and on the right until it reaches zero:

    - left: ``"spline"`` continues the first cubic piece (the spline's own end polynomial,
      the paper's rule); ``"hold"`` keeps the first maximum's value; ``"linear"`` continues
      the straight line through the first two maxima. A left extension that would reach
      zero or below before the release is an error (the envelope would not be positive).
    - right: the last cubic piece is continued past the last maximum up to its first zero,
      provided it keeps decreasing until then; if it turns upward first, the envelope
      continues instead with the straight line through the last two maxima (or, if these
      do not decrease, through the largest maximum and the last one).

    The envelope is zero after the zero ``t_end``. If ``t_end`` lies after the record's
    end, the time grid is extended (same step) to cover it: ``Envelope.t`` is then longer
    than ``t`` and the bandwidth integral still covers the whole support.

    Parameters
    ----------
    t, omega : numpy.ndarray
        Uniform time grid (s), starting at the release, and θ' (rad/s).
    min_separation, min_height, refine : float, float, bool
        As :func:`velocity_maxima` (paper: 0.75 s, 0.01 rad/s).
    left : str
        Left-edge rule, ``"spline"`` (default), ``"hold"`` or ``"linear"``.
    min_maxima : int
        Fewest maxima accepted (3: an Akima spline needs at least 3 points here).
    max_gap : float or None
        The maxima of an oscillation come every half period. A maximum farther than
        ``max_gap`` times the median spacing of the maxima before it from its predecessor
        does not belong to the decaying oscillation (noise after the pendulum has come to
        rest, a filter transient at the record's end): it and all later ones are ignored
        (``Envelope.n_ignored``). ``None`` keeps every maximum (the paper's bare rule).

    Returns
    -------
    Envelope

    Raises
    ------
    ValueError
        Fewer than ``min_maxima`` maxima (the message gives the counts, the thresholds and
        the record length), a non-uniform grid, an unknown ``left`` rule, or an envelope
        that is not positive on its support.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 60.0, 1 / 240)
    >>> env = envelope(t, np.exp(-0.05 * t) * np.cos(np.pi * t))
    >>> env.left, bool(np.all(env.values[: env.n_record] > 0)), env.extended
    ('spline', True, True)

    References
    ----------
    Paper appendix A3 (envelope rule); Akima (1970) [24]; docs/physics.md §3.
    """
    if left not in _LEFT_RULES:
        raise ValueError(f"left must be one of {_LEFT_RULES}, got {left!r}")
    t, omega, dt = _check_input(t, omega)
    tp, vp = _maxima(t, omega, dt, min_separation, min_height, refine)
    need = max(3, int(min_maxima))
    n_ignored = 0
    if max_gap is not None and tp.size > 2:
        k = _first_gap(np.diff(tp), float(max_gap))
        if k is not None:
            n_ignored = tp.size - (k + 1)
            tp, vp = tp[: k + 1], vp[: k + 1]
    if tp.size < need:
        raise ValueError(
            f"envelope: found {tp.size} maxima of |θ'| (at least {min_height} rad/s, "
            f"{min_separation} s apart), {need} required; the record has {t.size} samples "
            f"over {t[-1] - t[0]:.3f} s (too short or too quiet?)"
        )
    spline = _akima(tp, vp)
    t0 = float(t[0])

    # --- right edge: first zero of the last cubic, if it keeps decreasing until then ----
    c = spline.c[:, -1]  # last piece: c0 (x-x_k)^3 + c1 (x-x_k)^2 + c2 (x-x_k) + c3
    xk = float(spline.x[-2])
    last = float(tp[-1])
    s_last = last - xk
    t_end = None
    right = "spline"
    z = _decreasing_zero((float(c[0]), float(c[1]), float(c[2]), float(c[3])), s_last)
    if z is not None:
        t_end = xk + z
    if t_end is None:
        right = "linear"
        k = len(tp) - 1
        a = (vp[k] - vp[k - 1]) / (tp[k] - tp[k - 1])
        if not a < 0:
            j = int(np.argmax(vp))
            a = (vp[k] - vp[j]) / (tp[k] - tp[j]) if j < k else 0.0
        if not a < 0:
            raise ValueError(
                "envelope: the maxima do not decrease at the end of the record, the "
                "envelope cannot be extended to zero (record too short?)"
            )
        t_end = last - vp[k] / a
        line_slope = a

    # --- the grid covering [t0, t_end] --------------------------------------------------
    n_support = int(math.floor((t_end - t0) / dt)) + 2  # includes the first sample >= t_end
    n = max(t.size, n_support)
    grid = t0 + dt * np.arange(n)
    grid[: t.size] = t
    values = np.zeros(n)
    inside = grid < t_end
    tg = grid[inside]
    v = spline(tg)
    first = float(tp[0])
    before = tg < first
    if left == "hold":
        v[before] = vp[0]
    elif left == "linear":
        a0 = (vp[1] - vp[0]) / (tp[1] - tp[0])
        v[before] = vp[0] + a0 * (tg[before] - first)
    after = tg > last
    if right == "linear":
        v[after] = vp[-1] + line_slope * (tg[after] - last)
    values[inside] = v
    if np.any(values[inside] <= 0):
        bad = tg[values[inside] <= 0]
        raise ValueError(
            f"envelope: not positive on its support (at t = {bad[0]:.3f} s, left rule "
            f"{left!r}); try left='hold' or left='linear'"
        )
    return Envelope(
        t=grid,
        values=values,
        peak_times=tp,
        peak_values=vp,
        t_end=float(t_end),
        left=left,
        right=right,
        n_record=int(t.size),
        n_ignored=int(n_ignored),
    )
