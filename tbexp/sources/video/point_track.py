"""``method="paper"``: the tracking of paper appendix A3, exactly as it always was.

1. frames are decoded one at a time and only the regions that are needed are converted to
   grayscale;
2. a 60×60 window follows the black tracking point (its position predicted from the two
   previous frames, re-centred when the point is found off-centre); inside it a 2-D
   Gaussian smoothing with σ = 2 px, then the point's sub-pixel location
   (:func:`~tbexp.sources.video.locate.locate_point`);
3. calibration: the pixel scale from the white ball's diameter (sub-pixel circle fits in
   frames where it is nearly still), or given; the rest point, or the pivot, or given;
4. θ = atan2(Δx, Δy) from the pivot, ``L·scale`` pixels above the rest point;
5. θ' and θ'' as in the paper (``np.gradient``, 10 Hz zero-phase Butterworth, ``np.gradient``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ...model.apparatus import BALL_DIAMETER, LENGTH
from ...record import Record
from ...signal.differentiate import velocity_acceleration
from ..calibration import (
    BallFit,
    detect_ball,
    find_dark_blob,
    fit_arc_pivot,
    measure_ball,
    pivot_from_rest,
    pixel_to_angle,
)
from ..errors import CalibrationError, TrackLostError, VideoError
from .io import VideoInfo, open_video, probe_video, read_frames, resolve_fps, to_gray
from .locate import locate_point, smooth_window

__all__ = ["TrackQuality", "PointTrack", "track_point", "track_video_paper"]


@dataclass(frozen=True)
class TrackQuality:
    """Per-frame tracking diagnostics (arrays, one value per frame).

    Attributes
    ----------
    contrast:
        Ball level minus point level in the smoothed window (gray levels).
    area:
        Dark-blob area (px).
    recentred:
        The window was re-centred on the point (a large prediction error: impact, jerk).
    """

    contrast: np.ndarray
    area: np.ndarray
    recentred: np.ndarray

    def summary(self) -> dict[str, float]:
        """Scalars: minimum and median contrast, re-centred frames."""
        return {
            "min_contrast": float(np.min(self.contrast)),
            "median_contrast": float(np.median(self.contrast)),
            "recentred_frames": int(np.sum(self.recentred)),
        }


@dataclass(frozen=True)
class PointTrack:
    """The tracking point's pixel trajectory and the ball fits made on the way.

    Attributes
    ----------
    info:
        The video header.
    x_px, y_px:
        Point position per frame (px, image coordinates).
    quality:
        Per-frame diagnostics.
    ball_fits:
        Circle fits of the ball in frames where it was nearly still.
    ball_fit_frames:
        Their frame numbers.
    """

    info: VideoInfo
    x_px: np.ndarray
    y_px: np.ndarray
    quality: TrackQuality
    ball_fits: tuple[BallFit, ...]
    ball_fit_frames: tuple[int, ...]


def track_point(  # noqa: C901
    path: str | os.PathLike,
    *,
    window: int = 60,
    sigma: float = 2.0,
    start_px: tuple[float, float] | None = None,
    method: str = "centroid",
    min_contrast: float = 15.0,
    lost_contrast: float = 0.4,
    measure_ball_frames: bool = True,
    ball_speed_px: float = 0.3,
    ball_every: int = 24,
    frame_count_tolerance: int = 0,
    decoder_threads: int | None = None,
) -> PointTrack:
    """Follow the tracking point through a video: pixel trajectory and ball fits.

    Parameters
    ----------
    path:
        Video file.
    window:
        Side of the square window that follows the point (px).
    sigma:
        Gaussian smoothing inside the window (px).
    start_px:
        The point's position in the first frame (px); default: found automatically (the
        darkest blob on the brightest round blob).
    method:
        Sub-pixel location, see :func:`locate_point`.
    min_contrast:
        Minimum point contrast (gray levels) for a valid location.
    lost_contrast:
        The point counts as lost when its contrast falls below this fraction of the first
        frame's.
    measure_ball_frames:
        Fit the ball's circle in frames where the point moves less than ``ball_speed_px``
        px/frame, at most one every ``ball_every`` frames.
    frame_count_tolerance:
        Frames the decoder may deliver fewer than the header announces before the video
        counts as truncated.
    decoder_threads:
        Decoder threads (``CAP_PROP_N_THREADS``); default OpenCV's. 1 is best when several
        videos are tracked in parallel processes.

    Returns
    -------
    PointTrack

    Raises
    ------
    VideoError, TrackLostError
        Not a video, truncated, the point lost / out of the window / out of the frame.
    """
    path = os.fspath(path)
    info = probe_video(path)
    cap = open_video(path, decoder_threads)
    half = window // 2
    m = int(math.ceil(3 * sigma)) + 1 if sigma > 0 else 0
    xs: list[float] = []
    ys: list[float] = []
    contrast: list[float] = []
    area: list[int] = []
    recentred: list[bool] = []
    fits: list[BallFit] = []
    fit_frames: list[int] = []
    ball_offset = (0.0, 0.0)
    ball_r = None
    c_ref = None
    last_fit = -(10**9)
    try:
        for k, frame in read_frames(cap, info, frame_count_tolerance):
            fh, fw = frame.shape[:2]
            if k == 0:
                gray0 = to_gray(frame)
                if start_px is None:
                    try:
                        centre, r_coarse = detect_ball(gray0)
                        fit0 = measure_ball(gray0, centre, r_coarse)
                        px, py = find_dark_blob(gray0, (fit0.cx, fit0.cy), fit0.radius)
                    except ValueError as exc:
                        raise TrackLostError(f"cannot find the ball and its tracking point: {exc}", path=path, frame=0) from exc
                    ball_r = fit0.radius
                    ball_offset = (fit0.cx - px, fit0.cy - py)
                else:
                    px, py = float(start_px[0]), float(start_px[1])
                    try:
                        centre, r_coarse = detect_ball(gray0)
                        fit0 = measure_ball(gray0, centre, r_coarse)
                        if math.hypot(fit0.cx - px, fit0.cy - py) < fit0.radius:
                            ball_r = fit0.radius
                            ball_offset = (fit0.cx - px, fit0.cy - py)
                    except ValueError:
                        pass
                pred = (px, py)
            elif k == 1:
                pred = (xs[-1], ys[-1])
            else:
                pred = (2 * xs[-1] - xs[-2], 2 * ys[-1] - ys[-2])

            loc = None
            moved = False
            cx, cy = pred
            for _attempt in range(3):
                x0 = int(round(cx)) - half
                y0 = int(round(cy)) - half
                if x0 - m < 0 or y0 - m < 0 or x0 + window + m > fw or y0 + window + m > fh:
                    raise TrackLostError(
                        f"the tracking point left the frame (near x={cx:.1f}, y={cy:.1f} px in a {fw}x{fh} frame)",
                        path=path,
                        frame=k,
                    )
                region = to_gray(frame[y0 - m : y0 + window + m, x0 - m : x0 + window + m])
                sm = smooth_window(region, sigma)[m : m + window, m : m + window]
                loc = locate_point(sm, method=method, min_contrast=min_contrast)
                if loc is None:
                    break
                nx, ny = x0 + loc.x, y0 + loc.y
                if abs(loc.x - (half - 0.5)) <= 2.0 and abs(loc.y - (half - 0.5)) <= 2.0:
                    cx, cy = nx, ny
                    break
                moved = True
                cx, cy = nx, ny
            if loc is None or (c_ref is not None and loc.contrast < lost_contrast * c_ref):
                raise TrackLostError(
                    "the tracking point was lost: no dark point in the window (it left the window, or is hidden)",
                    path=path,
                    frame=k,
                )
            if loc.touches_border:
                raise TrackLostError("the tracking point left the window (it moved too far in one frame)", path=path, frame=k)
            if c_ref is None:
                c_ref = loc.contrast
            xs.append(x0 + loc.x)
            ys.append(y0 + loc.y)
            contrast.append(loc.contrast)
            area.append(loc.area)
            recentred.append(moved)

            if measure_ball_frames and ball_r is not None and k >= 1 and k - last_fit >= ball_every:
                speed = math.hypot(xs[-1] - xs[-2], ys[-1] - ys[-2])
                if speed < ball_speed_px:
                    bx, by = xs[-1] + ball_offset[0], ys[-1] + ball_offset[1]
                    rr = 1.45 * ball_r
                    bx0, by0 = max(0, int(bx - rr)), max(0, int(by - rr))
                    bx1, by1 = min(fw, int(bx + rr) + 2), min(fh, int(by + rr) + 2)
                    if bx1 - bx0 > ball_r and by1 - by0 > ball_r:  # rays leaving the frame are dropped
                        patch = to_gray(frame[by0:by1, bx0:bx1])
                        try:
                            f = measure_ball(patch, (bx - bx0, by - by0), ball_r)
                        except ValueError:
                            f = None
                        if f is not None:
                            fits.append(BallFit(f.cx + bx0, f.cy + by0, f.radius, f.rms_residual, f.n_points))
                            fit_frames.append(k)
                            last_fit = k
    finally:
        cap.release()
    quality = TrackQuality(np.asarray(contrast), np.asarray(area), np.asarray(recentred, bool))
    return PointTrack(info, np.asarray(xs), np.asarray(ys), quality, tuple(fits), tuple(fit_frames))


def track_video_paper(
    path: str | os.PathLike,
    *,
    length: float | None = LENGTH,
    scale_px_per_m: float | None = None,
    rest_px: tuple[float, float] | None = None,
    pivot_px: tuple[float, float] | None = None,
    rest: str = "auto",
    fps: float | None = None,
    confirm_fps: bool = False,
    window: int = 60,
    sigma: float = 2.0,
    start_px: tuple[float, float] | None = None,
    ball_diameter: float = BALL_DIAMETER,
    cutoff: float = 10.0,
    method: str = "centroid",
    settle_seconds: float = 1.0,
    settle_px: float = 0.5,
    min_sagitta_px: float = 20.0,
    mirror: bool = False,
    frame_count_tolerance: int = 0,
    min_contrast: float = 15.0,
    decoder_threads: int | None = None,
) -> Record:
    """``method="paper"``: track a pendulum video as in appendix A3 and return its :class:`~tbexp.record.Record`.

    Parameters
    ----------
    path:
        Video file (mp4, mov, avi… whatever OpenCV decodes).
    length:
        Pivot to ball centre L (m).
    scale_px_per_m:
        Pixel scale (px/m); default: measured from the ball (diameter ``ball_diameter``).
    rest_px:
        The rest point (px); default: measured (see ``rest``).
    pivot_px:
        The pivot (px), instead of ``rest_px``.
    rest:
        How to find the zero of the angle when neither ``rest_px`` nor ``pivot_px`` is given:
        ``"settled"`` — median of the last ``settle_seconds`` (the pendulum must have settled:
        peak-to-peak below ``settle_px``); ``"arc"`` — the pivot as the centre of the circle of
        radius ``L·scale`` on which the point runs (needs a sagitta ≥ ``min_sagitta_px``);
        ``"auto"`` — ``"arc"`` when the swing is large enough (it gives the true vertical,
        free of the friction dead band where the pendulum sticks), else ``"settled"``.
    fps:
        Frame rate (Hz); default the file's. A value that disagrees with the file's raises
        :class:`FrameRateError` unless ``confirm_fps=True``.
    window, sigma, start_px, method:
        Tracking window (px), smoothing σ (px), first location, sub-pixel method (see
        :func:`track_point`).
    ball_diameter:
        The ball's diameter (m) for the pixel scale.
    cutoff:
        Butterworth cut-off (Hz) for θ'.
    mirror:
        Positive angles to the image left (camera on the other side).
    frame_count_tolerance, min_contrast, decoder_threads:
        See :func:`track_point`.

    Returns
    -------
    Record
        ``t`` from 0 at the file's (or the confirmed) rate, θ, θ', θ''; ``meta``: source,
        path, rate, fps_file, scale and how it was found, rest point, pivot, length,
        ball radius, per-frame tracking quality (``meta["tracking"]``, a
        :class:`TrackQuality`) and its summary, and the pixel track.

    Raises
    ------
    VideoError
        Not a video, truncated (names the frame), the point lost (names the frame), fps
        mismatch (:class:`FrameRateError`), calibration impossible (:class:`CalibrationError`).
    """
    path = os.fspath(path)
    length = LENGTH if length is None else float(length)
    info = probe_video(path)
    rate = resolve_fps(info, fps, confirm_fps)
    trk = track_point(
        path,
        window=window,
        sigma=sigma,
        start_px=start_px,
        method=method,
        measure_ball_frames=scale_px_per_m is None,
        frame_count_tolerance=frame_count_tolerance,
        min_contrast=min_contrast,
        decoder_threads=decoder_threads,
    )
    n = trk.x_px.size
    if n < 32:
        raise VideoError(f"only {n} frames: too short for the differentiation filter (32 or more)", path=path)

    ball_radius_px = None
    if scale_px_per_m is None:
        if not trk.ball_fits:
            raise CalibrationError(
                "could not measure the ball (no still frame with a clean ball edge): give scale_px_per_m",
                path=path,
            )
        radii = np.array([f.radius for f in trk.ball_fits])
        ball_radius_px = float(np.median(radii))
        scale = 2.0 * ball_radius_px / float(ball_diameter)
        scale_method = f"ball ({len(radii)} fits)"
    else:
        scale = float(scale_px_per_m)
        scale_method = "given"
    R = float(length) * scale

    if pivot_px is not None:
        pivot = (float(pivot_px[0]), float(pivot_px[1]))
        rest_point = (pivot[0], pivot[1] + R)
        rest_method = "given pivot"
    elif rest_px is not None:
        rest_point = (float(rest_px[0]), float(rest_px[1]))
        pivot = pivot_from_rest(rest_point, length, scale)
        rest_method = "given"
    else:
        n_end = max(2, min(n, int(round(settle_seconds * rate))))
        ex, ey = trk.x_px[-n_end:], trk.y_px[-n_end:]
        settled = max(np.ptp(ex), np.ptp(ey)) <= settle_px
        sagitta = float(np.max(trk.y_px) - np.min(trk.y_px))
        if rest not in ("auto", "arc", "settled"):
            raise ValueError(f"rest must be 'auto', 'arc' or 'settled', got {rest!r}")
        use_arc = rest == "arc" or (rest == "auto" and sagitta >= min_sagitta_px)
        if use_arc:
            if sagitta < 2.0:
                raise CalibrationError(
                    f"the arc is too flat (sagitta {sagitta:.2f} px) to locate the pivot: give rest_px", path=path
                )
            pivot = fit_arc_pivot(trk.x_px, trk.y_px, R)
            rest_point = (pivot[0], pivot[1] + R)
            rest_method = f"arc fit (sagitta {sagitta:.1f} px)"
        else:
            if not settled:
                raise CalibrationError(
                    f"the pendulum has not settled in the last {settle_seconds:g} s (moves "
                    f"{max(np.ptp(ex), np.ptp(ey)):.2f} px) and its swing is too small for an arc fit: "
                    "give rest_px or a recording that ends at rest",
                    path=path,
                    frame=n - 1,
                )
            rest_point = (float(np.median(ex)), float(np.median(ey)))
            pivot = pivot_from_rest(rest_point, length, scale)
            rest_method = "settled end"

    theta = pixel_to_angle(trk.x_px, trk.y_px, pivot)
    if mirror:
        theta = -theta
    t = np.arange(n) / rate
    omega, alpha = velocity_acceleration(t, theta, cutoff=cutoff, order=3)
    meta = {
        "source": "video",
        "path": path,
        "rate": float(rate),
        "fps_file": info.fps,
        "n_frames": int(n),
        "resolution": (info.width, info.height),
        "length": float(length),
        "scale_px_per_m": float(scale),
        "scale_method": scale_method,
        "ball_radius_px": ball_radius_px,
        "ball_diameter": float(ball_diameter),
        "rest_px": rest_point,
        "rest_method": rest_method,
        "pivot_px": pivot,
        "window": int(window),
        "sigma": float(sigma),
        "method": method,
        "cutoff": float(cutoff),
        "tracking": trk.quality,
        **{f"tracking_{k}": v for k, v in trk.quality.summary().items()},
        "x_px": trk.x_px,
        "y_px": trk.y_px,
    }
    return Record(t=t, theta=theta, omega=np.asarray(omega), alpha=np.asarray(alpha), meta=meta)
