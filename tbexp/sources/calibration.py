"""Calibration math for video tracking: pure functions on arrays, no I/O.

- :func:`fit_circle` — algebraic (Kåsa) circle fit refined by Gauss–Newton;
- :func:`measure_ball` — sub-pixel radius and centre of the white ball from radial edge
  profiles (the pixel scale follows from the ball's known diameter);
- :func:`detect_ball` — coarse location of the brightest round blob in a frame;
- :func:`find_dark_blob` — the darkest blob (the tracking point) on the ball;
- :func:`pivot_from_rest`, :func:`fit_arc_pivot` — where the pivot is in the image;
- :func:`pixel_to_angle` — exact geometry, θ = atan2(Δx, Δy) from the pivot.

Image convention: pixel ``(row i, column j)`` has its centre at ``(x, y) = (j, i)``; the
image ``y`` axis points *down*, so the pivot is *above* the rest point:
``pivot = rest − (0, L·scale)``. A positive angle is a displacement to the image right.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "BallFit",
    "fit_circle",
    "measure_ball",
    "detect_ball",
    "find_dark_blob",
    "pivot_from_rest",
    "fit_arc_pivot",
    "pixel_to_angle",
]


@dataclass(frozen=True)
class BallFit:
    """A circle fitted to the ball's edge.

    Attributes
    ----------
    cx, cy:
        Centre (px, image coordinates).
    radius:
        Radius (px).
    rms_residual:
        RMS distance of the edge points from the circle (px).
    n_points:
        Edge points kept in the fit.
    """

    cx: float
    cy: float
    radius: float
    rms_residual: float
    n_points: int


def fit_circle(x: np.ndarray, y: np.ndarray, *, iterations: int = 5) -> tuple[float, float, float]:
    """Least-squares circle through points.

    Parameters
    ----------
    x, y:
        Point coordinates (at least 3, not collinear).
    iterations:
        Gauss–Newton steps on the geometric distance after the algebraic (Kåsa) start.

    Returns
    -------
    (cx, cy, r)
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.size < 3:
        raise ValueError(f"a circle fit needs at least 3 points, got {x.size}")
    mx, my = x.mean(), y.mean()
    u, v = x - mx, y - my
    a = np.column_stack([u, v, np.ones_like(u)])
    b = u * u + v * v
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    r = float(np.sqrt(sol[2] + cx * cx + cy * cy))
    for _ in range(iterations):
        dx, dy = u - cx, v - cy
        d = np.hypot(dx, dy)
        d[d == 0] = 1e-12
        res = d - r
        jac = np.column_stack([-dx / d, -dy / d, -np.ones_like(d)])
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        cx, cy, r = cx + step[0], cy + step[1], r + step[2]
        if np.max(np.abs(step)) < 1e-9:
            break
    return float(cx + mx), float(cy + my), float(abs(r))


def measure_ball(
    gray: np.ndarray,
    centre: tuple[float, float],
    radius: float,
    *,
    n_rays: int = 180,
    inner: float = 0.7,
    outer: float = 1.3,
    samples_per_px: float = 4.0,
) -> BallFit:
    """Sub-pixel circle of the bright ball's edge around a coarse guess.

    Along ``n_rays`` rays from the guessed centre, the image is sampled (bilinear) from
    ``inner·radius`` to ``outer·radius``; on each ray the edge is where the profile crosses
    half-way between the ball's level (inside) and the background's (outside), linearly
    interpolated. Rays without a clean bright-to-dark step (background as bright as the
    ball, another object) are dropped, then the circle is fitted, 3-σ outliers dropped and
    the circle fitted again.

    Parameters
    ----------
    gray:
        Grayscale image (any numeric dtype) containing the whole ball.
    centre, radius:
        Coarse guess (px), within ~20 % of the radius.
    n_rays, inner, outer, samples_per_px:
        Sampling of the radial profiles.

    Returns
    -------
    BallFit
    """
    img = np.ascontiguousarray(gray, dtype=np.float32)
    cx0, cy0 = float(centre[0]), float(centre[1])
    r0 = float(radius)
    n_s = max(16, int((outer - inner) * r0 * samples_per_px))
    rr = np.linspace(inner * r0, outer * r0, n_s)
    ang = np.linspace(0.0, 2 * np.pi, n_rays, endpoint=False)
    ca, sa = np.cos(ang)[:, None], np.sin(ang)[:, None]
    map_x = (cx0 + ca * rr[None, :]).astype(np.float32)
    map_y = (cy0 + sa * rr[None, :]).astype(np.float32)
    prof = cv2.remap(img, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    n_in = max(2, n_s // 6)
    lev_in = np.median(prof[:, :n_in], axis=1)
    lev_out = np.median(prof[:, -n_in:], axis=1)
    grad = np.gradient(cv2.GaussianBlur(np.nan_to_num(prof, nan=0.0), (0, 0), sigmaX=samples_per_px * 0.5, sigmaY=1e-3), axis=1)
    edge_x: list[float] = []
    edge_y: list[float] = []
    for k in range(n_rays):
        p = prof[k]
        if not np.all(np.isfinite(p)):
            continue
        step = lev_in[k] - lev_out[k]
        if step < 20.0:  # no clean bright-to-dark edge on this ray
            continue
        # the edge is the steepest descent of the profile (the inflection of the blurred
        # step), sub-sample by a parabola through the three samples around it: unlike a
        # half-level crossing it does not depend on the levels (shading, background)
        g = grad[k]
        j = int(np.argmin(g[1:-1])) + 1
        gm, g0, gp = g[j - 1], g[j], g[j + 1]
        curv = gm - 2.0 * g0 + gp
        f = 0.5 * (gm - gp) / curv if curv > 0 else 0.0
        if abs(f) > 1.0:
            continue
        r_edge = rr[j] + f * (rr[1] - rr[0])
        edge_x.append(cx0 + ca[k, 0] * r_edge)
        edge_y.append(cy0 + sa[k, 0] * r_edge)
    ex, ey = np.asarray(edge_x), np.asarray(edge_y)
    if ex.size < max(12, n_rays // 4):
        raise ValueError(f"only {ex.size} of {n_rays} rays found the ball's edge")
    cx, cy, r = fit_circle(ex, ey)
    res = np.hypot(ex - cx, ey - cy) - r
    keep = np.abs(res) <= max(3.0 * np.std(res), 0.05)
    if keep.sum() >= 12 and keep.sum() < ex.size:
        ex, ey = ex[keep], ey[keep]
        cx, cy, r = fit_circle(ex, ey)
        res = np.hypot(ex - cx, ey - cy) - r
    return BallFit(cx, cy, r, float(np.sqrt(np.mean(res**2))), int(ex.size))


def detect_ball(gray: np.ndarray, *, min_radius: float = 6.0) -> tuple[tuple[float, float], float]:
    """Coarse centre and radius of the brightest round blob (the white ball).

    The smoothed frame is thresholded half-way between its median (the background) and
    its 99.9th percentile (the ball, the brightest thing in view); the bright contour of
    largest area whose shape is round (area / enclosing-circle area ≥ 0.6) is the ball.

    Parameters
    ----------
    gray:
        Grayscale frame (uint8).
    min_radius:
        Smaller blobs are ignored (px).

    Returns
    -------
    ((cx, cy), radius)

    Raises
    ------
    ValueError
        No round bright blob.
    """
    g = cv2.GaussianBlur(np.asarray(gray, np.uint8), (0, 0), 2.0)
    lo, hi = np.percentile(g[::4, ::4], [50.0, 99.9])
    if hi - lo < 20.0:
        raise ValueError("no bright ball in the frame (the frame is nearly uniform)")
    _, mask = cv2.threshold(g, 0.5 * (lo + hi), 255, cv2.THRESH_BINARY)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    best = None
    for c in contours:
        area = cv2.contourArea(c)
        (x, y), r = cv2.minEnclosingCircle(c)
        if r < min_radius or area < 0.6 * np.pi * r * r:
            continue
        if best is None or area > best[0]:
            # the enclosed area includes the dark point (external contour, holes filled)
            best = (area, (float(x), float(y)), float(np.sqrt(area / np.pi)))
    if best is None:
        raise ValueError("no bright round blob (the white ball) in the frame")
    return best[1], best[2]


def find_dark_blob(gray: np.ndarray, centre: tuple[float, float], radius: float) -> tuple[float, float]:
    """The darkest blob inside the ball: the tracking point's approximate centre.

    Parameters
    ----------
    gray:
        Grayscale frame.
    centre, radius:
        The ball (px); the search is restricted to ``0.85·radius``.

    Returns
    -------
    (x, y) in image coordinates (px).

    Raises
    ------
    ValueError
        Nothing markedly darker than the ball inside it.
    """
    gray = np.asarray(gray)
    h, w = gray.shape[:2]
    r = 0.85 * float(radius)
    x0, x1 = max(0, int(centre[0] - r) - 8), min(w, int(centre[0] + r) + 9)
    y0, y1 = max(0, int(centre[1] - r) - 8), min(h, int(centre[1] + r) + 9)
    if x1 <= x0 or y1 <= y0:
        raise ValueError("the ball is outside the frame")
    g = cv2.GaussianBlur(np.asarray(gray[y0:y1, x0:x1], np.float32), (0, 0), 2.0)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inside = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= r**2
    vals = g[inside]
    if vals.size == 0:
        raise ValueError("the ball is outside the frame")
    white = np.percentile(vals, 80)
    dark = vals.min()
    if white - dark < 20.0:
        raise ValueError("no dark tracking point on the ball")
    mask = (inside & (g < 0.5 * (white + dark))).astype(np.uint8)
    n, labels, stats, cents = cv2.connectedComponentsWithStats(mask)
    if n < 2:
        raise ValueError("no dark tracking point on the ball")
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return float(cents[k][0]) + x0, float(cents[k][1]) + y0


def pivot_from_rest(rest_px: tuple[float, float], length: float, scale_px_per_m: float) -> tuple[float, float]:
    """The pivot in the image: ``length·scale`` pixels *above* the rest point (y grows down)."""
    return float(rest_px[0]), float(rest_px[1]) - float(length) * float(scale_px_per_m)


def fit_arc_pivot(x: np.ndarray, y: np.ndarray, radius_px: float) -> tuple[float, float]:
    """The pivot as the centre of the circle of known radius that the tracked point runs on.

    Parameters
    ----------
    x, y:
        Tracked positions (px).
    radius_px:
        ``L·scale`` (px).

    Returns
    -------
    (px, py) of the pivot (above the points).
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    R = float(radius_px)
    k = int(np.argmax(y))
    cx, cy = x[k], y[k] - R
    for _ in range(30):
        dx, dy = x - cx, y - cy
        d = np.hypot(dx, dy)
        res = d - R
        jac = np.column_stack([-dx / d, -dy / d])
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        cx, cy = cx + step[0], cy + step[1]
        if np.max(np.abs(step)) < 1e-7:
            break
    return float(cx), float(cy)


def pixel_to_angle(x: np.ndarray, y: np.ndarray, pivot_px: tuple[float, float]) -> np.ndarray:
    """Pendulum angle from the point's pixel position, exact geometry.

    Parameters
    ----------
    x, y:
        Point positions (px, image coordinates, y down).
    pivot_px:
        The pivot (px).

    Returns
    -------
    θ = atan2(x − x_p, y − y_p) (rad): zero straight below the pivot, positive to the right.
    """
    return np.arctan2(np.asarray(x, float) - pivot_px[0], np.asarray(y, float) - pivot_px[1])
