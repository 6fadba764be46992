"""``track_video``: a video file → a :class:`~tbexp.record.Record` (``method="auto"`` or ``"paper"``).

``method="auto"`` (the default) works on ordinary recordings with no hints:

1. the bob is found and followed (:mod:`.detect`, :mod:`.track`);
2. a circle fitted to its path gives the pivot (also out of the frame) and the arm (px);
   a path that is not a circle is rejected (:mod:`.geometry`); an arc too flat or too short
   for the fit takes the pivot from the rod's lines if a rod shows (:mod:`._rod_pivot`);
3. θ = atan2 about the pivot, minus the rest point's angle (settled tail, swing symmetry,
   or the image vertical, in that order of preference; see :func:`~.geometry.rest_angle`);
4. time comes from the container's timestamps; a variable frame rate is detected and θ is
   resampled (cubic spline) onto a uniform grid before it is differentiated;
5. the scale (px/m) from a given ``scale_px_per_m``, else the arm and a given ``length``,
   else the bob's size and a given ``ball_diameter``, else the small-amplitude period;
6. θ', θ'' as for every measured record (10 Hz zero-phase low-pass).

The record's ``meta["quality"]`` says what was done and how well: per-frame confidence,
gaps interpolated, frames re-detected, variable frame rate and resampling, flicker,
rotation, the arc's residual, the scale and rest methods. ``meta["figures"]`` holds the
contact sheet (PNG bytes), which the study runner logs with the test.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from ...record import Record
from ...signal.differentiate import velocity_acceleration
from ..errors import CalibrationError, VideoError
from .geometry import (
    ArcFit,
    angles_about,
    fit_arc,
    oscillation_period,
    over_the_top,
    rest_angle,
    scale_from_period,
    unwrapped_angles,
)
from .io import frame_timing, resolve_fps
from .track import AutoTrack, track_auto

__all__ = ["METHODS", "track_video", "record_from_track"]

METHODS = ("auto", "paper")
#: Relative arm error per px of localisation bias (1 / sagitta) above which a free circle
#: fit warns that the arc is too short for the arm to be well determined (sagitta < 5 px).
SHORT_ARC_BIAS = 0.2
_PAPER_LOCATE = ("centroid", "quadratic")


def _fill_gaps(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    ok = np.isfinite(v)
    if ok.all():
        return v
    return np.interp(t, t[ok], v[ok])


def short_arc_message(arc: ArcFit, path: str) -> str | None:
    """The warning for a free circle fit to an arc too short to fix the arm (``None`` if it is not)."""
    if arc.method != "circle fit" or arc.radius_bias_per_px <= SHORT_ARC_BIAS:
        return None
    return (f"{path}: the arc is short (sagitta {arc.sagitta:.1f} px): a localisation bias of 0.5 px between the "
            f"bottom and the ends of the swing changes the arm ({arc.radius:.0f} ± {arc.radius_sigma:.0f} px) and the "
            f"angle's scale by {50 * arc.radius_bias_per_px:.0f} %; give pivot_px, or the length with "
            "scale_px_per_m or ball_diameter")


def _rod_pivot_or_raise(trk: AutoTrack, exc: ValueError):
    """The pivot from the rod's lines (:mod:`._rod_pivot`) when the arc is too flat to fit; else ``exc`` again."""
    if "too flat" not in str(exc):
        raise exc
    from ._rod_pivot import rod_pivot

    rod = rod_pivot(trk)
    if rod is None:
        raise ValueError(f"{exc}; no rod line shows the pivot either") from None
    return rod


def _camera_roll_deg(camera: np.ndarray | None) -> float:
    """Peak-to-peak of the camera path's rotation (deg; 0 for a fixed camera)."""
    if camera is None or not len(camera):
        return 0.0
    return float(np.degrees(np.nanmax(np.arctan2(camera[:, 1, 0], camera[:, 0, 0]))
                            - np.nanmin(np.arctan2(camera[:, 1, 0], camera[:, 0, 0]))))


def _candidate(m) -> dict:
    """A mover of the detection look (:class:`~._movers.Mover`) as plain numbers."""
    return {"start_px": m.start, "pivot_px": m.pivot, "arm_px": m.arm, "swing_px": m.swing, "arc_rms_px": m.arc_rms,
            "turns": m.turns, "period_frames": m.period_frames, "size_px": m.size, "pendulum": m.is_pendulum}


def _period(t: np.ndarray, theta: np.ndarray, tops: np.ndarray, noise: float) -> tuple[float, int, str]:
    """The swing's period (:func:`~.geometry.oscillation_period`), after the last full rotation if there were any; ``(period, n, kind)``.

    With full rotations (``tops``: where the angle passes over the top) the swing is measured
    after the last of them, on the angle taken back to (−π, π]; if it makes no whole swing
    there, the period is the mean time of a revolution (between passes over the top in the
    same direction), ``kind = "revolution"``.
    """
    if tops.size == 0:
        amp = float(np.max(np.abs(theta)))
        period, n = oscillation_period(t, theta, hysteresis=max(5 * noise, 0.05 * amp))
        return period, n, "swing"
    after = theta[tops[-1] + 1 :]
    after = (after + math.pi) % (2 * math.pi) - math.pi
    if after.size >= 3:
        amp = float(np.max(np.abs(after)))
        period, n = oscillation_period(t[tops[-1] + 1 :], after, hysteresis=max(5 * noise, 0.05 * amp))
        if n >= 1:
            return period, n, "swing after the last full rotation"
    sign = np.sign(theta[tops + 1] - theta[tops])
    same = tops[sign == sign[-1]]
    if same.size >= 2:
        # each pass's time, interpolated to where the angle crosses the top (an odd multiple of π)
        a, b = theta[same], theta[same + 1]
        top = (2.0 * np.floor((np.maximum(a, b) + math.pi) / (2 * math.pi)) - 1.0) * math.pi
        tc = t[same] + (top - a) / (b - a) * (t[same + 1] - t[same])
        return float((tc[-1] - tc[0]) / (same.size - 1)), int(same.size - 1), "revolution"
    return float("nan"), 0, "swing"


def record_from_track(  # noqa: C901
    trk: AutoTrack,
    *,
    length: float | None = None,
    scale_px_per_m: float | None = None,
    ball_diameter: float | None = None,
    rest_px: tuple[float, float] | None = None,
    pivot_px: tuple[float, float] | None = None,
    rest: str = "auto",
    fps: float | None = None,
    confirm_fps: bool = False,
    cutoff: float = 10.0,
    mirror: bool = False,
    settle_seconds: float = 1.0,
    min_periods: int = 1,
    figures: bool = True,
) -> Record:
    """The geometry, timing and differentiation of an :class:`AutoTrack` (see :func:`track_video`).

    The decoded frames are the truth, not the header (:class:`~.io.StreamReport`): the rate
    is the decoded timestamps' (of the new content, where frames repeat).
    """
    stream = trk.stream
    info, path = trk.info, trk.info.path
    found = stream.content_fps if stream is not None else None
    rate = resolve_fps(info, fps, confirm_fps, found)
    file_rate = found if found is not None else info.fps
    tscale = file_rate / rate if math.isfinite(file_rate) else 1.0
    n = trk.frames.size
    timing = frame_timing(trk.times_ms, n, rate, scale=tscale)
    t_raw = timing.t
    x = _fill_gaps(t_raw, trk.x_px)
    y = _fill_gaps(t_raw, trk.y_px)
    last = int(trk.frames[-1])

    scale = None if scale_px_per_m is None else float(scale_px_per_m)
    scale_method = "given" if scale is not None else None
    blob_scale = None if not ball_diameter else trk.detection.size / float(ball_diameter)
    known_r = None
    if length:
        s0 = scale if scale is not None else blob_scale
        known_r = None if s0 is None else float(length) * s0
    try:
        if pivot_px is not None:
            pivot = (float(pivot_px[0]), float(pivot_px[1]))
            arm = float(np.median(np.hypot(x - pivot[0], y - pivot[1])))
            arc_method, arc_rms, sagitta = "given pivot", float("nan"), float("nan")
            arm_sigma, arm_bias = 0.0, 0.0
        else:
            rod = None
            try:
                arc = fit_arc(x, y, radius_px=known_r)
            except ValueError as exc:
                rod = _rod_pivot_or_raise(trk, exc)  # too flat an arc: the rod's lines may still show the pivot
                sagitta = float("nan")
            else:
                msg = short_arc_message(arc, path)
                if msg:  # a short arc: a rod's lines, if they show, fix the pivot better (second cue)
                    from ._rod_pivot import rod_pivot

                    rod = rod_pivot(trk)
                    if rod is None:
                        warnings.warn(msg, stacklevel=2)
                sagitta = arc.sagitta
            if rod is not None:
                pivot = rod.pivot
                arm = float(np.median(np.hypot(x - pivot[0], y - pivot[1])))
                arc_method, arc_rms = "rod lines", rod.rms_px
                arm_sigma, arm_bias = float(rod.sigma[1]), 0.0
            else:
                pivot, arm, arc_method, arc_rms = arc.pivot, arc.radius, arc.method, arc.rms_residual
                arm_sigma, arm_bias = arc.radius_sigma, arc.radius_bias_per_px
    except ValueError as exc:
        raise CalibrationError(str(exc), path=path, frame=last) from None

    theta_v = unwrapped_angles(x, y, pivot)  # continuous through the top: a full rotation adds 2π
    theta_frame = None
    if trk.camera is not None and trk.x_image is not None and trk.y_image is not None:
        # the same angle measured in each frame, about the pivot carried there by the camera path: it differs
        # from the scene's by the camera's roll (kept for comparison with references made in the frame)
        from ._rod_pivot import pivot_in_frames

        pxf, pyf = pivot_in_frames(pivot, trk.camera)
        if np.all(np.isfinite(pxf)):
            theta_frame = np.arctan2(_fill_gaps(t_raw, trk.x_image) - pxf, _fill_gaps(t_raw, trk.y_image) - pyf)
    if rest_px is not None:
        th_rest, rest_method = float(angles_about([rest_px[0]], [rest_px[1]], pivot)[0]), "given"
    else:
        try:
            th_rest, rest_method = rest_angle(theta_v, timing.rate, mode=rest, settle_seconds=settle_seconds)
        except ValueError as exc:
            raise CalibrationError(str(exc), path=path, frame=last) from None
    th_rest = float((th_rest + math.pi) % (2 * math.pi) - math.pi)  # a place on the circle: its angle in (−π, π]
    theta = theta_v - th_rest
    if theta_frame is not None:
        theta_frame = theta_frame - th_rest
    if mirror:
        theta = -theta
    tops = over_the_top(theta)

    noise = float(np.median(np.abs(np.diff(theta, 2)))) / math.sqrt(6) * 1.4826
    period, n_per, period_kind = _period(t_raw, theta, tops, noise)
    amp = float(np.max(np.abs(theta)))
    if n_per < min_periods:
        dur = t_raw[-1] - t_raw[0]
        raise VideoError(
            f"the clip is shorter than one period of the swing ({dur:.2f} s, {n} frames, no full oscillation "
            "found): record at least one full swing", path=path, frame=last)

    if scale is None and length:
        scale, scale_method = arm / float(length), "arm length and the given length"
    if scale is None and blob_scale is not None:
        scale, scale_method = blob_scale, "bob size and the given ball_diameter"
    if scale is None and math.isfinite(period) and period_kind == "swing" and amp < 0.999 * math.pi:
        from scipy.special import ellipk

        t0 = period * math.pi / (2.0 * float(ellipk(math.sin(0.5 * amp) ** 2)))  # the small-amplitude period (exact at any amplitude)
        scale, scale_method = scale_from_period(arm, t0), "small-amplitude period (point mass)"

    if timing.variable:
        from scipy.interpolate import CubicSpline

        t = np.arange(int(math.floor((t_raw[-1] - t_raw[0]) * timing.rate)) + 1) / timing.rate
        theta_u = CubicSpline(t_raw - t_raw[0], theta)(t)
    else:
        t, theta_u = t_raw, theta
    omega, alpha = velocity_acceleration(t, theta_u, cutoff=cutoff, order=3)

    b = trk.brightness
    quality = {
        "confidence": trk.score,
        "min_confidence": float(np.min(trk.score)),
        "median_confidence": float(np.median(trk.score)),
        "gaps": trk.gaps,
        "interpolated_frames": int(np.sum(~np.isfinite(trk.x_px))),
        "redetected_frames": int(trk.research.size),
        "first_frame": int(trk.frames[0]),
        "variable_frame_rate": bool(timing.variable),
        "frame_interval_jitter": float(timing.jitter),
        "resampled": bool(timing.variable),
        "timestamps": timing.source,
        "flicker": float(np.std(b) / max(np.mean(b), 1e-9)),
        "rotation": int(info.rotation),
        "arc_method": arc_method,
        "arc_rms_px": arc_rms,
        "arc_sagitta_px": sagitta,
        "camera_roll_deg": _camera_roll_deg(trk.camera),
        "arm_sigma_px": float(arm_sigma),
        "arm_rel_error_per_px_bias": float(arm_bias),
        "background_changed_fraction": trk.detection.changed_fraction,
        "camera_shift_px": trk.camera_shift_px,
        "camera_followed": trk.camera is not None,
        "localisation": trk.localisation,
        "candidates": [_candidate(m) for m in trk.detection.candidates],
        "bob": int(trk.detection.chosen),
        "bob_choice": trk.detection.choice,
        "working_factor": int(trk.factor),
        "container": list(stream.findings) if stream is not None else [],
        "fps_header": float(info.fps),
        "fps_found": float(file_rate),
        "frames_header": int(info.n_frames),
        "frames_decoded": int(stream.frames) if stream is not None else -1,
        "repeated_frames_dropped": int(stream.repeats) if stream is not None else 0,
        "full_rotations": int(tops.size),
        "full_rotation_frames": [int(trk.frames[k + 1]) for k in tops],
        "period_kind": period_kind,
    }
    rest_pt = (pivot[0] + arm * math.sin(th_rest), pivot[1] + arm * math.cos(th_rest))
    meta = {
        "source": "video",
        "path": path,
        "method": "auto",
        "rate": float(timing.rate),
        "fps_file": info.fps,
        "codec": info.codec,
        "n_frames": int(n),
        "resolution": (info.width, info.height),
        "length": None if length is None else float(length),
        "scale_px_per_m": None if scale is None else float(scale),
        "scale_method": scale_method,
        "bob_diameter_px": float(trk.detection.size),
        "ball_diameter": ball_diameter,
        "pivot_px": pivot,
        "arm_px": float(arm),
        "rest_px": rest_pt,
        "rest_method": rest_method,
        "period": period,
        "omega_observed": 2 * math.pi / period if math.isfinite(period) else float("nan"),
        "cutoff": float(cutoff),
        "quality": quality,
        "tracking_min_confidence": quality["min_confidence"],
        "tracking_interpolated_frames": quality["interpolated_frames"],
        "x_px": x,
        "y_px": y,
        "t_frames": t_raw,
        "theta_frame": None if theta_frame is None else (-theta_frame if mirror else theta_frame),
        "frames": (stream.raw_index[trk.frames] if stream is not None and stream.raw_index.size > int(trk.frames[-1])
                   else np.asarray(trk.frames)),  # each frame's number in the file
    }
    rec = Record(t=t, theta=theta_u, omega=np.asarray(omega), alpha=np.asarray(alpha), meta=meta)
    if figures:
        from .overlay import contact_sheet

        meta["figures"] = {"video_track.png": contact_sheet(trk, rec)}
    return rec


def track_video(path: str | os.PathLike, *, method: str = "auto", **options) -> Record:
    """Track a pendulum video and return its :class:`~tbexp.record.Record`.

    Parameters
    ----------
    path : str or os.PathLike
        Video file (mp4, mov, mkv, avi…; H.264, HEVC, MPEG-4, MJPEG: what OpenCV's FFmpeg decodes).
    method : str
        ``"auto"`` (default): any ordinary recording, no hints (see the module docstring
        and docs/video.md). ``"paper"``: paper appendix A3 exactly (white ball with a
        black point, 60×60 window, σ = 2 px, darkness centroid); its options are those of
        :func:`~tbexp.sources.video.point_track.track_video_paper`. ``"centroid"`` and
        ``"quadratic"`` (the paper's sub-pixel methods, the old meaning of ``method``)
        select ``"paper"`` with that sub-pixel method.
    **options : dict
        ``method="auto"``: ``length`` (m), ``scale_px_per_m``, ``ball_diameter`` (m),
        ``rest_px``, ``pivot_px``, ``rest`` (``auto|settled|symmetry|vertical``), ``fps`` and
        ``confirm_fps``, ``start_px`` (a hint near the bob, always honoured), ``bob`` (of several
        movers, candidate ``bob``, from 1: ``meta["quality"]["candidates"]``), ``cutoff`` (Hz), ``mirror``,
        ``settle_seconds``, ``min_score`` (confidence threshold), ``frame_count_tolerance``,
        ``decoder_threads``, ``figures`` (contact sheet in ``meta["figures"]``).

    Returns
    -------
    Record

    Raises
    ------
    VideoError
        Every bad input, naming the file and the frame (subclasses: TrackLostError,
        FrameRateError, CalibrationError).

    Examples
    --------
    >>> rec = track_video("clip.mp4", length=1.168)  # doctest: +SKIP
    >>> rec.meta["quality"]["variable_frame_rate"]  # doctest: +SKIP
    False
    """
    if method in _PAPER_LOCATE:
        options["method"] = method
        method = "paper"
    if method == "paper":
        from .point_track import track_video_paper

        return track_video_paper(path, **options)
    if method != "auto":
        raise ValueError(f"method must be 'auto' or 'paper', got {method!r}")
    track_keys = {"start_px", "bob", "min_score", "frame_count_tolerance", "decoder_threads"}
    ignored = {"window", "sigma", "settle_px", "min_sagitta_px", "min_contrast"}  # paper-only knobs
    if options.get("fps") is not None and not options.get("confirm_fps"):
        # a given rate is checked against the decoded frames' before tracking: a wrong one is bad
        # input, found first (one more decoding pass, only when a rate is given unconfirmed)
        from .io import inspect_stream, probe_video

        resolve_fps(probe_video(path), options["fps"], False, inspect_stream(path).content_fps)
    trk = track_auto(path, **{k: v for k, v in options.items() if k in track_keys})
    rec_opts = {k: v for k, v in options.items() if k not in track_keys | ignored}
    return record_from_track(trk, **rec_opts)
