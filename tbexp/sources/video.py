"""Track the pendulum in a video (paper appendix A3) and return a :class:`~tbexp.record.Record`.

The chain:

1. frames are decoded one at a time (``cv2.VideoCapture``; the video is never held in
   memory) and only the regions that are needed are converted to grayscale;
2. a 60×60 window follows the black tracking point (its position predicted from the two
   previous frames, re-centred when the point is found off-centre); inside it a 2-D
   Gaussian smoothing with σ = 2 px (``cv2.GaussianBlur``), then the point's sub-pixel
   location (:func:`locate_point`: the darkness-weighted centroid of the dark blob, the
   default, or a quadratic fit around the minimum);
3. calibration: the pixel scale from the ball's diameter (sub-pixel circle fits of the white
   ball in frames where it is nearly still: turning points and the settled end), or given;
   the rest point, or the pivot directly (see :func:`track_video`), or given;
4. the angle by exact geometry, θ = atan2(Δx, Δy) from the pivot, which is ``L·scale``
   pixels above the rest point (image y grows downward);
5. θ' and θ'' as in the paper: ``np.gradient``, zero-phase 3rd-order Butterworth low-pass at
   10 Hz, ``np.gradient`` again.

Every bad input raises a :class:`~tbexp.sources.errors.SourceError` (a ``ValueError``)
naming the file and, where it applies, the frame.

Command line::

    python -m tbexp.sources.video track clip.mp4 [--fps 240 --confirm-fps] [--out clip.csv]
    python -m tbexp.sources.video render clip.mp4 --case case2 --theta0 11.2 --duration 20
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from ..record import Record
from ..signal.differentiate import velocity_acceleration
from .calibration import (
    BallFit,
    detect_ball,
    find_dark_blob,
    fit_arc_pivot,
    measure_ball,
    pivot_from_rest,
    pixel_to_angle,
)
from .errors import CalibrationError, FrameRateError, TrackingError, VideoError

__all__ = [
    "PointLocation",
    "VideoInfo",
    "TrackQuality",
    "PointTrack",
    "smooth_window",
    "locate_point",
    "probe_video",
    "track_point",
    "track_video",
    "main",
]

#: Relative tolerance between a given frame rate and the file's before it is a mismatch.
FPS_TOLERANCE = 1e-3


# ---------------------------------------------------------------------------------------
# pure tracking math
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PointLocation:
    """The tracking point found in one window.

    Attributes
    ----------
    x, y:
        Sub-pixel position in window coordinates (px; pixel centres at integers).
    contrast:
        Ball level minus the point's darkest level in the smoothed window (gray levels).
    area:
        Pixels of the dark blob (darker than half-way).
    touches_border:
        The dark blob reaches the window's edge (the point is leaving the window).
    """

    x: float
    y: float
    contrast: float
    area: int
    touches_border: bool


def smooth_window(region: np.ndarray, sigma: float = 2.0) -> np.ndarray:
    """2-D Gaussian smoothing (σ in px) as float32; ``sigma <= 0`` returns a float copy."""
    region = np.asarray(region, np.float32)
    if sigma <= 0:
        return region.copy()
    return cv2.GaussianBlur(region, (0, 0), float(sigma), borderType=cv2.BORDER_REFLECT)


def locate_point(window: np.ndarray, *, method: str = "centroid", min_contrast: float = 15.0) -> PointLocation | None:
    """Sub-pixel location of the dark tracking point in a (smoothed) window.

    Parameters
    ----------
    window:
        Smoothed grayscale window, bright ball around a dark point.
    method:
        ``"centroid"``: the centroid of the darkness ``(thr − I)`` over the connected dark
        blob around the minimum, ``thr`` half-way between the minimum and the ball level
        (80th percentile of the window). ``"quadratic"``: vertex of a least-squares 2-D
        quadratic over the 5×5 pixels around the minimum.
    min_contrast:
        Below this contrast (gray levels) there is no point: returns ``None``.

    Returns
    -------
    PointLocation or None
    """
    win = np.asarray(window, np.float32)
    h, w = win.shape
    flat = win.ravel()
    k = int(np.argmin(flat))
    vmin = float(flat[k])
    white = float(np.partition(flat, int(0.8 * (flat.size - 1)))[int(0.8 * (flat.size - 1))])
    contrast = white - vmin
    if not contrast >= min_contrast:
        return None
    iy, ix = divmod(k, w)
    thr = vmin + 0.5 * contrast
    mask = (win < thr).astype(np.uint8)
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    comp = labels == labels[iy, ix]
    area = int(comp.sum())
    touches = bool(comp[0, :].any() or comp[-1, :].any() or comp[:, 0].any() or comp[:, -1].any())
    if method == "centroid":
        ys, xs = np.nonzero(comp)
        wts = thr - win[ys, xs]
        sw = float(wts.sum())
        x, y = float((wts * xs).sum() / sw), float((wts * ys).sum() / sw)
    elif method == "quadratic":
        if not (2 <= ix < w - 2 and 2 <= iy < h - 2):
            x, y = float(ix), float(iy)
        else:
            dy, dx = np.mgrid[-2:3, -2:3]
            z = win[iy - 2 : iy + 3, ix - 2 : ix + 3].ravel().astype(float)
            dx, dy = dx.ravel().astype(float), dy.ravel().astype(float)
            a = np.column_stack([np.ones_like(dx), dx, dy, dx * dx, dx * dy, dy * dy])
            c, *_ = np.linalg.lstsq(a, z, rcond=None)
            hess = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
            try:
                off = np.linalg.solve(hess, -c[1:3])
            except np.linalg.LinAlgError:
                off = np.zeros(2)
            if not np.all(np.isfinite(off)) or np.max(np.abs(off)) > 2.0:
                off = np.clip(np.nan_to_num(off), -2.0, 2.0)
            x, y = ix + float(off[0]), iy + float(off[1])
    else:
        raise ValueError(f"method must be 'centroid' or 'quadratic', got {method!r}")
    return PointLocation(x, y, contrast, area, touches)


# ---------------------------------------------------------------------------------------
# video I/O and the tracking loop
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoInfo:
    """What the file's header says.

    Attributes
    ----------
    path:
        The file.
    fps:
        Stored frame rate (Hz; ``nan`` if none).
    n_frames:
        Frame count in the header (``-1`` if unknown).
    width, height:
        Frame size (px).
    """

    path: str
    fps: float
    n_frames: int
    width: int
    height: int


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


def _open(path: str, threads: int | None = None) -> cv2.VideoCapture:
    if not os.path.exists(path):
        raise VideoError("video file does not exist", path=path)
    if os.path.isdir(path):
        raise VideoError("expected a video file, got a folder", path=path)
    if threads is None:
        cap = cv2.VideoCapture(path)
    else:
        cap = cv2.VideoCapture(path, cv2.CAP_ANY, [cv2.CAP_PROP_N_THREADS, int(threads)])
    if not cap.isOpened():
        cap.release()
        raise VideoError("not a video OpenCV can open (unknown container or codec, or a damaged file)", path=path)
    return cap


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """The header of a video: frame rate, frame count, size.

    Raises
    ------
    VideoError
        The file does not exist or is not a video.
    """
    path = os.fspath(path)
    cap = _open(path)
    try:
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        n = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    finally:
        cap.release()
    if not (fps > 0 and math.isfinite(fps)):
        fps = float("nan")
    return VideoInfo(path, fps, n if n > 0 else -1, w, h)


def _gray(region: np.ndarray) -> np.ndarray:
    if region.ndim == 2:
        return region
    if region.shape[2] == 1:
        return region[:, :, 0]
    return cv2.cvtColor(region, cv2.COLOR_BGR2GRAY)


def _read_frames(cap: cv2.VideoCapture, info: VideoInfo, tolerance: int):
    """Yield (index, BGR frame) and check the count against the header at the end."""
    k = 0
    while True:
        try:
            ok, frame = cap.read()
        except cv2.error as exc:  # pragma: no cover - decoder crash
            raise VideoError(f"decoding failed: {exc}", path=info.path, frame=k) from exc
        if not ok or frame is None:
            break
        yield k, frame
        k += 1
    if k == 0:
        raise VideoError("no frame could be decoded (not a video, or an unsupported codec)", path=info.path, frame=0)
    if info.n_frames > 0 and k < info.n_frames - tolerance:
        raise VideoError(
            f"truncated video: decoding stopped after {k} of the {info.n_frames} frames the header announces",
            path=info.path,
            frame=k,
        )


def track_point(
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
    VideoError, TrackingError
        Not a video, truncated, the point lost / out of the window / out of the frame.
    """
    path = os.fspath(path)
    info = probe_video(path)
    cap = _open(path, decoder_threads)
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
        for k, frame in _read_frames(cap, info, frame_count_tolerance):
            fh, fw = frame.shape[:2]
            if k == 0:
                gray0 = _gray(frame)
                if start_px is None:
                    try:
                        centre, r_coarse = detect_ball(gray0)
                        fit0 = measure_ball(gray0, centre, r_coarse)
                        px, py = find_dark_blob(gray0, (fit0.cx, fit0.cy), fit0.radius)
                    except ValueError as exc:
                        raise TrackingError(f"cannot find the ball and its tracking point: {exc}", path=path, frame=0) from exc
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
            for attempt in range(3):
                x0 = int(round(cx)) - half
                y0 = int(round(cy)) - half
                if x0 - m < 0 or y0 - m < 0 or x0 + window + m > fw or y0 + window + m > fh:
                    raise TrackingError(
                        f"the tracking point left the frame (near x={cx:.1f}, y={cy:.1f} px in a {fw}x{fh} frame)",
                        path=path,
                        frame=k,
                    )
                region = _gray(frame[y0 - m : y0 + window + m, x0 - m : x0 + window + m])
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
                raise TrackingError(
                    "the tracking point was lost: no dark point in the window (it left the window, or is hidden)",
                    path=path,
                    frame=k,
                )
            if loc.touches_border:
                raise TrackingError("the tracking point left the window (it moved too far in one frame)", path=path, frame=k)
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
                        patch = _gray(frame[by0:by1, bx0:bx1])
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


def _resolve_fps(info: VideoInfo, fps: float | None, confirm_fps: bool) -> float:
    if fps is None:
        if not math.isfinite(info.fps):
            raise FrameRateError("the file stores no frame rate: give fps=", path=info.path)
        return info.fps
    fps = float(fps)
    if not (fps > 0 and math.isfinite(fps)):
        raise FrameRateError(f"fps must be positive, got {fps!r}", path=info.path)
    if math.isfinite(info.fps) and abs(fps - info.fps) > FPS_TOLERANCE * info.fps and not confirm_fps:
        raise FrameRateError(
            f"the configured frame rate {fps:g} Hz disagrees with the file's {info.fps:g} Hz; "
            "if the camera captured at the configured rate (e.g. slow-motion footage stored at a "
            "playback rate), set confirm_fps=True",
            path=info.path,
        )
    return fps


def track_video(
    path: str | os.PathLike,
    *,
    length: float = 1.168,
    scale_px_per_m: float | None = None,
    rest_px: tuple[float, float] | None = None,
    pivot_px: tuple[float, float] | None = None,
    rest: str = "auto",
    fps: float | None = None,
    confirm_fps: bool = False,
    window: int = 60,
    sigma: float = 2.0,
    start_px: tuple[float, float] | None = None,
    ball_diameter: float = 0.0508,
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
    """Track a pendulum video and return its :class:`~tbexp.record.Record`.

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
    info = probe_video(path)
    rate = _resolve_fps(info, fps, confirm_fps)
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


# ---------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------


def _pair(text: str) -> tuple[float, float]:
    parts = text.replace("x", ",").split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected two numbers 'X,Y', got {text!r}")
    return float(parts[0]), float(parts[1])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m tbexp.sources.video {track,render} ...``; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m tbexp.sources.video", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p_t = sub.add_parser("track", help="track a video and print / write the angle time series")
    p_t.add_argument("path")
    p_t.add_argument("--fps", type=float, default=None, help="capture frame rate (Hz); default the file's")
    p_t.add_argument("--confirm-fps", action="store_true", help="accept an --fps that differs from the file's")
    p_t.add_argument("--length", type=float, default=1.168, help="pivot to ball centre (m)")
    p_t.add_argument("--scale", type=float, default=None, help="pixel scale (px/m); default from the ball")
    p_t.add_argument("--ball-diameter", type=float, default=0.0508, help="ball diameter (m)")
    p_t.add_argument("--rest", type=_pair, default=None, metavar="X,Y", help="rest point (px)")
    p_t.add_argument("--start", type=_pair, default=None, metavar="X,Y", help="tracking point in frame 0 (px)")
    p_t.add_argument("--window", type=int, default=60)
    p_t.add_argument("--sigma", type=float, default=2.0)
    p_t.add_argument("--mirror", action="store_true", help="positive angles to the image left")
    p_t.add_argument("--out", default=None, help="write t, theta, omega, alpha to this csv file")

    p_r = sub.add_parser("render", help="render a simulated release into a synthetic video")
    p_r.add_argument("path")
    p_r.add_argument("--case", default="case2")
    p_r.add_argument("--theta0", type=float, default=11.2, help="release angle (deg)")
    p_r.add_argument("--duration", type=float, default=20.0)
    p_r.add_argument("--fps", type=float, default=240.0)
    p_r.add_argument("--scale", type=float, default=None, help="pixel scale (px/m)")
    p_r.add_argument("--resolution", type=_pair, default=(1920, 1080), metavar="WxH")
    p_r.add_argument("--noise", type=float, default=2.0, help="sensor noise (gray levels)")
    p_r.add_argument("--codec", default="mp4v")
    p_r.add_argument("--seed", type=int, default=0)

    args = parser.parse_args(argv)
    try:
        if args.command == "track":
            rec = track_video(
                args.path,
                length=args.length,
                scale_px_per_m=args.scale,
                rest_px=args.rest,
                fps=args.fps,
                confirm_fps=args.confirm_fps,
                window=args.window,
                sigma=args.sigma,
                start_px=args.start,
                ball_diameter=args.ball_diameter,
                mirror=args.mirror,
            )
            mt = rec.meta
            print(f"{mt['path']}: {mt['n_frames']} frames at {mt['rate']:g} Hz")
            print(f"  scale {mt['scale_px_per_m']:.2f} px/m ({mt['scale_method']}), rest point "
                  f"({mt['rest_px'][0]:.2f}, {mt['rest_px'][1]:.2f}) px ({mt['rest_method']})")
            print(f"  theta from {np.degrees(rec.theta.min()):.3f} to {np.degrees(rec.theta.max()):.3f} deg, "
                  f"min contrast {mt['tracking_min_contrast']:.1f}")
            if args.out:
                from .csvfile import write_csv_record

                write_csv_record(rec, args.out)
                print(f"  wrote {args.out}")
        else:
            from ..model.simulate import simulate
            from .render import DEFAULT_SCALE_PX_PER_M, render_video

            rec = simulate(args.case, args.theta0, duration=args.duration, rate=args.fps)
            out = render_video(
                rec,
                args.path,
                scale_px_per_m=args.scale or DEFAULT_SCALE_PX_PER_M,
                resolution=(int(args.resolution[0]), int(args.resolution[1])),
                fps=args.fps,
                noise=args.noise,
                codec=args.codec,
                seed=args.seed,
            )
            print(f"wrote {out.path}: {out.n_frames} frames {out.resolution[0]}x{out.resolution[1]} at {out.fps:g} Hz, "
                  f"scale {out.scale_px_per_m:g} px/m, rest point ({out.rest_px[0]:.2f}, {out.rest_px[1]:.2f}) px")
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
