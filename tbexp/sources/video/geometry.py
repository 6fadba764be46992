"""Geometry from the trajectory: circle fit → pivot and arm, θ, rest point, scale, period.

Pure functions on arrays. The tracked point of a rigid pendulum runs on a circle about the
pivot (any point fixed to the bob does, whatever its offset from the bob's centre), so a
circle fit to the path gives the pivot — also when it is outside the frame — and the arm in
pixels; the angle is then θ = atan2(x − x_p, y − y_p) about the fitted pivot (image y
down, positive to the image right), minus the angle of the rest point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..calibration import fit_arc_pivot, fit_circle

__all__ = [
    "G",
    "ArcFit",
    "fit_arc",
    "angles_about",
    "unwrapped_angles",
    "over_the_top",
    "rest_angle",
    "oscillation_period",
    "scale_from_period",
]

#: Standard gravity (m/s²).
G = 9.80665
#: A path that spans at least this many degrees about its fitted circle's centre is a large
#: swing (or rotations): the circle is determined by the path itself, whatever the arc's
#: orientation; it must reach below the pivot (a hanging pendulum), not lie wholly above it.
LARGE_SWING_DEG = 100.0


@dataclass(frozen=True)
class ArcFit:
    """The circle the tracked point runs on.

    Attributes
    ----------
    pivot:
        Centre (px; may lie outside the frame).
    radius:
        Arm length (px).
    rms_residual:
        RMS distance of the points from the circle (px).
    sagitta:
        Height of the arc above its chord (px): how well the circle is determined.
    method:
        ``"circle fit"`` (pivot and radius from the path) or ``"known radius"`` (only the
        pivot fitted, the radius given: a flat arc).
    radius_sigma:
        Standard error of the fitted radius (px) from the points' scatter about the circle
        (0 for a known radius). Random scatter only: see :attr:`radius_bias_per_px`.
    radius_bias_per_px:
        Relative error of the radius per px of systematic error of the arc's height (a bob
        located 1 px too high at the bottom of the swing than at its ends):
        ``1 / sagitta``. A short arc (small sagitta) makes the arm, and with it the angle's
        scale, sensitive to any localisation bias.
    """

    pivot: tuple[float, float]
    radius: float
    rms_residual: float
    sagitta: float
    method: str
    radius_sigma: float = 0.0
    radius_bias_per_px: float = 0.0


def _sagitta(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Arc height above the principal axis, the chord length, and the axis' tilt (rad from horizontal)."""
    pts = np.column_stack([x - x.mean(), y - y.mean()])
    _, _, vt = np.linalg.svd(pts, full_matrices=False)
    u = pts @ vt[0]
    v = pts @ vt[1]
    chord = float(np.ptp(u))
    # fit v = a u² + b u + c; the sagitta is the quadratic's rise over the chord
    a = np.polyfit(u, v, 2)[0]
    tilt = math.atan2(abs(vt[0][1]), abs(vt[0][0]))
    return abs(a) * (0.5 * chord) ** 2, chord, tilt


def fit_arc(
    x: np.ndarray,
    y: np.ndarray,
    *,
    radius_px: float | None = None,
    min_sagitta: float = 3.0,
    max_residual: float = 0.02,
) -> ArcFit:
    """Fit the pendulum's arc: the pivot and the arm length (px).

    Parameters
    ----------
    x, y:
        Tracked positions (px, image coordinates, y down); ``nan`` are ignored.
    radius_px:
        The arm length if known (``length × scale``): used when the arc is too flat for
        a free fit.
    min_sagitta:
        Arc height (px) above which the radius is always fitted freely; below it, the
        radius is fitted if the arc stands 30 times above the points' scatter (and at
        least 1 px), else the given radius is used.
    max_residual:
        Largest RMS residual, as a fraction of the chord, for the path to count as a circle.

    Returns
    -------
    ArcFit

    Raises
    ------
    ValueError
        The path is not a pendulum's arc (it runs vertically, the pivot would be below the
        bob, or the points scatter about the circle), or is too flat to fit and no radius
        was given. The message says which.

    Examples
    --------
    >>> th = np.radians(np.linspace(-10, 10, 200))
    >>> fit = fit_arc(300 + 900 * np.sin(th), -500 + 900 * np.cos(th))
    >>> [round(v, 6) for v in (*fit.pivot, fit.radius)]
    [300.0, -500.0, 900.0]
    """
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = np.asarray(x, float)[ok], np.asarray(y, float)[ok]
    if x.size < 10:
        raise ValueError(f"only {x.size} tracked points: too few for the arc")
    large = _large_swing(x, y, max_residual)
    if large is not None:
        return large
    sag, chord, tilt = _sagitta(x, y)
    if chord < 1.0:
        raise ValueError(f"the bob hardly moves (its path is {chord:.2f} px long)")
    if tilt > math.radians(50):
        raise ValueError(f"the path runs {math.degrees(tilt):.0f}° from the horizontal, not on a pendulum's arc "
                         "(a bob on a spring? a rotated clip without rotation metadata?)")
    free = None
    if sag >= 1.0:
        cx, cy, r = fit_circle(x, y, iterations=20)
        rms_free = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2)))
        if sag >= min(min_sagitta, 30.0 * rms_free) or radius_px is None and sag >= min_sagitta:
            free = (cx, cy, r)
    if free is not None:
        cx, cy, r = free
        method = "circle fit"
    elif radius_px is not None:
        cx, cy = fit_arc_pivot(x, y, float(radius_px))
        r = float(radius_px)
        method = "known radius"
    else:
        raise ValueError(f"the arc is too flat to find the pivot (sagitta {sag:.2f} px over a {chord:.0f} px chord): "
                         "give the length and ball_diameter (or scale_px_per_m), or pivot_px")
    res = np.hypot(x - cx, y - cy) - r
    rms = float(np.sqrt(np.mean(res**2)))
    if rms > max(0.5, max_residual * chord):
        raise ValueError(f"the path is not a circle: the points scatter {rms:.1f} px about the best circle "
                         f"({100 * rms / chord:.1f} % of the swing; a bob on a spring? a camera that moved?)")
    if not cy < float(np.min(y)):
        raise ValueError(f"the fitted pivot ({cx:.0f}, {cy:.0f}) px is not above the bob: not a hanging pendulum")
    sigma = _radius_sigma(x, y, cx, cy, r) if method == "circle fit" else 0.0
    return ArcFit((float(cx), float(cy)), float(r), rms, float(sag), method, sigma, 1.0 / max(float(sag), 1e-9))


def _large_swing(x: np.ndarray, y: np.ndarray, max_residual: float) -> ArcFit | None:
    """The circle of a path that spans :data:`LARGE_SWING_DEG` or more about it (a large swing, full rotations), else ``None``.

    Such a path fixes its circle whatever its orientation (a swing past the horizontal runs
    vertically at its ends; a rotation is the whole circle): the tilt and sagitta tests of
    a short arc do not apply. It must reach below the pivot by half the radius.
    """
    if float(np.ptp(x)) + float(np.ptp(y)) < 10.0:
        return None
    try:
        cx, cy, r = fit_circle(x, y, iterations=20)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(r)) or r <= 0:
        return None
    span = math.degrees(float(np.ptp(unwrapped_angles(x, y, (cx, cy)))))
    if span < LARGE_SWING_DEG:
        return None
    rms = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2)))
    if rms > max(0.5, max_residual * r):
        raise ValueError(f"the path is not a circle: the points scatter {rms:.1f} px about the best circle "
                         f"({100 * rms / r:.1f} % of its radius; a bob on a spring? a camera that moved?)")
    if not float(np.max(y)) > cy + 0.5 * r:
        raise ValueError(f"the path never passes below the fitted pivot ({cx:.0f}, {cy:.0f}) px: not a hanging pendulum")
    sag = r * (1.0 - math.cos(math.radians(min(span, 360.0)) / 2))
    sigma = _radius_sigma(x, y, cx, cy, r)
    return ArcFit((float(cx), float(cy)), float(r), rms, float(sag), "circle fit", sigma, 1.0 / max(float(sag), 1e-9))


def _radius_sigma(x: np.ndarray, y: np.ndarray, cx: float, cy: float, r: float) -> float:
    """Standard error of a circle fit's radius: (JᵀJ)⁻¹ of the geometric residuals, times their variance."""
    dx, dy = x - cx, y - cy
    d = np.hypot(dx, dy)
    jac = np.column_stack([-dx / d, -dy / d, -np.ones_like(d)])
    res = d - r
    dof = max(x.size - 3, 1)
    try:
        cov = np.linalg.inv(jac.T @ jac) * float(res @ res) / dof
    except np.linalg.LinAlgError:
        return float("inf")
    return float(math.sqrt(max(cov[2, 2], 0.0)))


def angles_about(x: ArrayLike, y: ArrayLike, pivot: tuple[float, float]) -> np.ndarray:
    """θ = atan2(x − x_p, y − y_p) (rad): zero straight below the pivot, positive to the image right."""
    return np.arctan2(np.asarray(x, float) - pivot[0], np.asarray(y, float) - pivot[1])


def unwrapped_angles(x: np.ndarray, y: np.ndarray, pivot: tuple[float, float]) -> np.ndarray:
    """:func:`angles_about`, unwrapped: continuous through the top of the circle (a full rotation adds 2π), from the first angle in (−π, π]."""
    th = angles_about(x, y, pivot)
    ok = np.isfinite(th)
    if ok.sum() >= 2:
        th = th.copy()
        th[ok] = np.unwrap(th[ok])
    return th


def over_the_top(theta: np.ndarray) -> np.ndarray:
    """Indices ``k`` where the unwrapped angle passes over the top of the circle between ``k`` and ``k + 1`` (an odd multiple of π): the full rotations.

    Examples
    --------
    >>> over_the_top(np.array([0.0, 2.0, 3.5, 5.0, 9.0, 10.0])).tolist()  # π between 2 and 3.5, 3π between 9 and 10
    [1, 4]
    """
    th = np.asarray(theta, float)
    turn = np.floor((th + math.pi) / (2 * math.pi))
    return np.nonzero(np.diff(turn) != 0)[0]


def _extrema(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the turning points of a swing: maxima and minima that stand out of the noise."""
    from scipy.signal import find_peaks

    th = np.asarray(theta, float)
    noise = 1.4826 * float(np.median(np.abs(np.diff(th, 2)))) / math.sqrt(6)
    prom = max(8.0 * noise, 0.02 * float(np.ptp(th)))
    return find_peaks(th, prominence=prom)[0], find_peaks(-th, prominence=prom)[0]


def _impacts(th: np.ndarray, turns: np.ndarray, sharp: float = 0.3) -> bool:
    """Some turning points are impacts: the bob still moves fast in the frames next to them.

    At a smooth turning point the step between frames is ~ω·dt of the swing's fastest step;
    at an impact (a barrier) the velocity reverses within a frame, the step stays large.
    """
    step = np.abs(np.diff(th))
    fast = float(np.max(step)) if step.size else 0.0
    if fast <= 0 or turns.size < 2:
        return False
    turns = turns[(turns > 0) & (turns < th.size - 1)]
    s = np.maximum(step[turns - 1], step[turns]) / fast
    return bool(np.mean(s > sharp) > 0.2)


#: A swing is symmetric about its centre if it spends between these fractions of its whole
#: periods above it (exactly half for any swing in a symmetric potential) ...
SYMMETRIC_TIME = (0.4, 0.6)
#: ... and if its centre, half-period by half-period, moves by less than this fraction of its
#: amplitude as the swing decays (a barrier holds one turning point while the other decays:
#: the centre follows the amplitude).
SYMMETRIC_DRIFT = 0.05


def _time_beyond(th: np.ndarray, centre: float, turns: np.ndarray) -> float:
    """The fraction of the whole periods (first to last maximum) that the swing spends above ``centre``."""
    span = th[turns[0] : turns[-1]] if turns.size >= 2 else th
    return float(np.mean(span > centre)) if span.size else 0.5


def rest_angle(
    theta: np.ndarray,
    rate: float,
    *,
    mode: str = "auto",
    settle_seconds: float = 1.0,
    settle_angle: float = 2e-4,
) -> tuple[float, str]:
    """The angle of the rest point about the pivot, and how it was found.

    Parameters
    ----------
    theta:
        Angle about the pivot from the image vertical (rad), per frame.
    rate:
        Frames per second.
    mode:
        ``"settled"``: the median of the last ``settle_seconds`` (the bob must have come to
        rest: peak-to-peak ≤ ``settle_angle``); ``"symmetry"``: the centre of the swing, the
        median over the half-periods of (minimum + mean of the neighbouring maxima) / 2,
        exact for a linear decay; ``"vertical"``: straight below the pivot (a level camera);
        ``"auto"``: settled if the clip ends at rest, else symmetry if the swing turns
        smoothly on both sides, spends half its time on each side of that centre
        (:data:`SYMMETRIC_TIME`) and the centre stays put as the swing decays
        (:data:`SYMMETRIC_DRIFT`), else vertical: impacts on a barrier, or a barrier or
        magnets that the bob meets too slowly for a frame to show the impact, make the swing
        asymmetric, and its centre is not the rest point.

    Returns
    -------
    (angle, method)
    """
    th = np.asarray(theta, float)
    n_end = max(2, min(th.size, int(round(settle_seconds * rate))))
    tail = th[-n_end:]
    settled = float(np.ptp(tail)) <= settle_angle
    if mode == "settled" or (mode == "auto" and settled):
        if not settled:
            raise ValueError(f"the bob has not settled in the last {settle_seconds:g} s "
                             f"(it moves {math.degrees(np.ptp(tail)):.3f}°)")
        return float(np.median(tail)), "settled end"
    if mode == "vertical":
        return 0.0, "vertical (level camera)"
    imax, imin = _extrema(th)
    centres, amplitudes = [], []
    for k in imin:
        before, after = imax[imax < k], imax[imax > k]
        if before.size and after.size:
            top = 0.5 * (th[before[-1]] + th[after[0]])
            centres.append(0.5 * (th[k] + top))
            amplitudes.append(0.5 * (top - th[k]))
    if mode == "symmetry" and not centres:
        raise ValueError("less than one full swing: the centre of the swing is undefined")
    impacts = drifts = False
    if centres:
        c = float(np.median(centres))
        if mode == "symmetry":
            return c, "swing symmetry"
        impacts = _impacts(th, np.concatenate([imax, imin]))
        drifts = len(centres) >= 2 and float(np.ptp(centres)) > SYMMETRIC_DRIFT * float(np.median(amplitudes))
        if not impacts and not drifts and SYMMETRIC_TIME[0] <= _time_beyond(th, c, imax) <= SYMMETRIC_TIME[1]:
            return c, "swing symmetry"
    if mode not in ("auto", "symmetry"):
        raise ValueError(f"rest must be 'auto', 'settled', 'symmetry' or 'vertical', got {mode!r}")
    if not centres:
        return 0.0, "vertical (level camera; too few swings for the symmetry)"
    if impacts:
        return 0.0, "vertical (level camera; impacts make the swing asymmetric)"
    if drifts:
        return 0.0, "vertical (level camera; the swing is asymmetric: its centre follows its decay, as against a barrier)"
    return 0.0, "vertical (level camera; the swing is asymmetric: unequal times on the two sides of its centre)"


def oscillation_period(t: np.ndarray, theta: np.ndarray, *, hysteresis: float = 0.0) -> tuple[float, int]:
    """Mean period from the upward zero crossings of ``theta`` (linearly interpolated).

    A crossing counts only when ``theta`` went below ``-hysteresis`` before it and rises
    above ``+hysteresis`` after it (noise about the rest point makes no crossings).

    Returns
    -------
    (period, n_periods)
        ``(nan, 0)`` with fewer than two upward crossings (less than one period).

    Examples
    --------
    >>> t = np.arange(0, 10, 0.01)
    >>> round(oscillation_period(t, np.sin(2 * np.pi * t / 1.7 + 0.3))[0], 6)
    1.7
    """
    th = np.asarray(theta, float)
    t = np.asarray(t, float)
    ok = np.isfinite(th)
    t, th = t[ok], th[ok]
    h = float(hysteresis)
    tc, state, last_up = [], 0, None
    for k in range(th.size - 1):
        if th[k] < 0 <= th[k + 1]:
            last_up = t[k] - th[k] * (t[k + 1] - t[k]) / (th[k + 1] - th[k])
        v = th[k + 1]
        if v < -h:
            state = -1
        elif v > h and state == -1:
            state = 1
            if last_up is not None:
                tc.append(last_up)
    if len(tc) < 2:
        return float("nan"), 0
    return float((tc[-1] - tc[0]) / (len(tc) - 1)), len(tc) - 1


def scale_from_period(radius_px: float, period: float, ball_radius_m: float = 0.0) -> float:
    """Pixel scale (px/m) from the small-amplitude period of a ball on a light string.

    A physical pendulum (a ball of radius r at distance L) swings with
    T = 2π √((L² + 2r²/5) / (g L)); L is solved from T (the ball radius in metres if known,
    else a point mass), and the scale is ``radius_px / L``.

    Examples
    --------
    >>> L = 1.0
    >>> T = 2 * np.pi * np.sqrt(L / G)
    >>> round(float(scale_from_period(1000.0, T)), 6)
    1000.0
    """
    leq = G * (period / (2 * math.pi)) ** 2  # L + 2r²/(5L) = leq
    r2 = 0.4 * ball_radius_m**2
    length = 0.5 * (leq + math.sqrt(max(leq * leq - 4 * r2, 0.0)))
    return float(radius_px) / length
