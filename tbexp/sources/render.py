"""Render a record (simulated or measured) into a synthetic video of the pendulum.

What the camera of paper appendix A3 would see: a white ball (2 in) with a small black
tracking point at its centre, moving on its arc below a pivot that is above the frame,
in front of a textured background; sensor noise, optical blur, motion blur over the
exposure and the codec's compression (OpenCV ``VideoWriter``, ``mp4v`` by default).

Realism knobs for testing the tracker on what real cameras record: frame rate and
variable frame timing (``frame_times``), the ball's colour (``ball_color``), a specular
highlight (``highlight``), no tracking point (``point_diameter=0``), textured, cluttered
(a barrier block and magnets in view) or plain-wall backgrounds, the pivot in or out of
the frame (``scale_px_per_m``, ``rest_px``), lighting flicker (``flicker``), motion blur
(``exposure``), sensor noise (``noise``), H.264/HEVC compression (``codec="h264"``, PyAV),
rotation metadata (``rotation``) and partial occlusion (``occluders``). :data:`BALLS` holds
ready-made bobs (``white`` with its black point as in the paper, ``steel``, ``red``).

The geometry is orthographic: ``x = x_rest + s·L·sin θ``, ``y = y_pivot + s·L·cos θ`` with
the pixel scale ``s`` (px/m) and ``y_pivot = y_rest − s·L`` (image y grows downward).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..model.apparatus import BALL_DIAMETER, LENGTH
from ..record import Record
from .scene import BALLS, make_background
from .video_writer import FrameWriter, jittered_times

__all__ = ["RenderedVideo", "RenderSettings", "render_video", "make_background", "jittered_times", "BALLS", "DEFAULT_SCALE_PX_PER_M"]

#: A phone camera (≈70° horizontal field of view) 14 in from the pendulum, full HD:
#: 1920 px over ≈0.49 m.
DEFAULT_SCALE_PX_PER_M = 3900.0


@dataclass(frozen=True)
class RenderedVideo:
    """What was rendered, with the ground truth the tracker should recover.

    Attributes
    ----------
    path:
        The video file.
    n_frames, fps, resolution:
        Frames written, frame rate (Hz), ``(width, height)``.
    scale_px_per_m, length:
        Pixel scale and pendulum length used.
    rest_px, pivot_px:
        Rest point and pivot (px, image coordinates).
    t, theta:
        Frame times (s, from 0) and the record's angle at those times (rad).
    x_px, y_px:
        The ball centre's true position at each frame time (px).
    """

    path: str
    n_frames: int
    fps: float
    resolution: tuple[int, int]
    scale_px_per_m: float
    length: float
    rest_px: tuple[float, float]
    pivot_px: tuple[float, float]
    t: np.ndarray
    theta: np.ndarray
    x_px: np.ndarray
    y_px: np.ndarray


def _record_length(record: Record, default: float = LENGTH) -> float:
    params = record.meta.get("params") if isinstance(record.meta, dict) else None
    for source in (params, record.meta):
        try:
            value = source["length"]  # type: ignore[index]
        except (TypeError, KeyError):
            continue
        try:
            return float(value)
        except (TypeError, ValueError):
            continue
    model = record.meta.get("model")
    if model is not None and hasattr(model, "length"):
        return float(model.length)
    return default


@dataclass(frozen=True)
class RenderSettings:
    """Every knob of :func:`render_video`: the camera, the scene, the ball and the realism.

    Attributes
    ----------
    scale_px_per_m:
        Pixel scale (px/m). The default, 3900 px/m, is a phone camera 14 in away in full HD;
        keep it with a smaller ``resolution`` for fast tests (the frame then crops the scene).
    resolution:
        ``(width, height)`` in px.
    fps:
        Frame rate (Hz); default the record's rate.
    duration:
        Seconds to render (default: the whole record).
    length:
        Pivot to ball centre (m); default the record's model length, else 1.168 m.
    rest_px:
        Where the ball hangs at rest (px); default: placed so that the whole swing of the
        record is centred in the frame.
    ball_diameter, point_diameter:
        Sizes (m) of the white ball and the black point at its centre.
    ball_level, point_level:
        Gray levels of the ball (at its centre) and of the point.
    shading:
        Relative darkening of the ball at its rim (a lit sphere).
    background:
        See :func:`make_background`.
    noise:
        Standard deviation of the Gaussian sensor noise (gray levels).
    optical_blur:
        Standard deviation of the lens' Gaussian point-spread function (px, 0 for none).
    exposure:
        Exposure time as a fraction of the frame interval (motion blur); 0 for none.
    subframes:
        Positions averaged over the exposure (motion blur).
    codec:
        FourCC passed to ``cv2.VideoWriter`` (``mp4v``, ``MJPG``…), or ``h264``/``hevc``
        (libx264/libx265 through PyAV; see :mod:`tbexp.sources.video_writer`).
    mirror:
        Positive angles to the image left instead of right.
    seed:
        Random seed (noise, texture).
    ball_color:
        The ball's colour (B, G, R levels at its centre); default a gray ball at
        ``ball_level``. A coloured video is written.
    highlight:
        Peak of a specular highlight (gray levels added; 0 for none), a Gaussian spot
        up and left of the ball's centre (a lamp above the camera), fixed to the ball.
    frame_times:
        Capture time of every frame (s, from 0): variable frame timing, written as real
        per-frame timestamps (PyAV). Default ``k / fps``.
    flicker:
        ``(amplitude, frequency[, phase])``: the scene light is ``1 + amplitude·sin(2π f t + phase)``
        (averaged over the exposure; phase 0.7 rad by default, so that 120 Hz sampled at
        240 fps is not caught at its zeros), as under mains lighting (100/120 Hz).
    occluders:
        Static rectangles ``(x0, y0, x1, y1, level)`` in px drawn in front of the ball
        (a magnet, the barrier): partial occlusion.
    rotation:
        Rotation metadata (clockwise degrees, 0/90/180/270; mp4): the frames are stored
        turned and the container says how to display them upright.
    crf:
        Quality of the H.264/HEVC encoder (23: FFmpeg's default; higher is worse).
    """

    scale_px_per_m: float = DEFAULT_SCALE_PX_PER_M
    resolution: tuple[int, int] = (1920, 1080)
    fps: float | None = None
    duration: float | None = None
    length: float | None = None
    rest_px: tuple[float, float] | None = None
    ball_diameter: float = BALL_DIAMETER
    point_diameter: float = 0.006
    ball_level: float = 235.0
    point_level: float = 25.0
    shading: float = 0.12
    background: str | float = "texture"
    noise: float = 2.0
    optical_blur: float = 0.8
    exposure: float = 0.5
    subframes: int = 5
    codec: str = "mp4v"
    mirror: bool = False
    seed: int = 0
    ball_color: tuple[float, float, float] | None = None
    highlight: float = 0.0
    frame_times: np.ndarray | None = None
    flicker: tuple[float, ...] | None = None
    occluders: tuple[tuple[float, float, float, float, float], ...] = ()
    rotation: int = 0
    crf: int = 23


def _settings(settings: RenderSettings | None, knobs: dict[str, Any]) -> RenderSettings:
    """``settings`` (default: the defaults) with the ``knobs`` given by name over it; a misspelt knob is a TypeError naming it."""
    base = RenderSettings() if settings is None else settings
    known = [f.name for f in dataclasses.fields(RenderSettings)]
    for key in knobs:
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise TypeError(f"render_video() got an unexpected keyword argument {key!r}{hint}")
    return dataclasses.replace(base, **knobs) if knobs else base


def render_video(  # noqa: C901 - one loop over frames with every realism knob
    record: Record,
    path: str | os.PathLike,
    settings: RenderSettings | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    **knobs: Any,
) -> RenderedVideo:
    """Write a synthetic video of ``record`` and return the ground truth.

    Parameters
    ----------
    record:
        Any record (its ``t``, ``theta``); the angle is interpolated (linearly) at the
        video's frame and sub-frame times when the video's rate differs from the record's.
    path:
        Output file (``.mp4`` for ``mp4v``, ``.avi`` for ``MJPG``…).
    settings:
        The knobs (:class:`RenderSettings`); default its defaults.
    **knobs:
        Any field of :class:`RenderSettings` by name (``resolution=(1280, 320)``,
        ``noise=3.0``…), over ``settings``.
    progress:
        Called as ``progress(frames drawn, n_frames)`` after each frame (a progress bar).

    Returns
    -------
    RenderedVideo
    """
    o = _settings(settings, knobs)
    w, h = int(o.resolution[0]), int(o.resolution[1])
    fps = float(record.rate if o.fps is None else o.fps)
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps must be positive, got {fps!r}")
    s = float(o.scale_px_per_m)
    L = _record_length(record) if o.length is None else float(o.length)
    t_rec = np.asarray(record.t, float) - float(record.t[0])
    th_rec = np.asarray(record.theta, float)
    t_end = t_rec[-1] if o.duration is None else min(float(o.duration), t_rec[-1])
    if o.frame_times is None:
        n_frames = int(math.floor(t_end * fps + 1e-9)) + 1
        t_frames = np.arange(n_frames) / fps
    else:
        t_frames = np.asarray(o.frame_times, float)
        t_frames = t_frames[t_frames <= t_end + 1e-12]
        n_frames = t_frames.size
    sign = -1.0 if o.mirror else 1.0

    def position(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        th = np.interp(t, t_rec, th_rec)
        return sign * s * L * np.sin(th), s * L * (1.0 - np.cos(th))  # relative to rest, y up

    rest_px = o.rest_px
    if rest_px is None:
        dx, up = position(t_frames)
        rest_x = 0.5 * w - 0.5 * (dx.min() + dx.max())
        rest_y = 0.5 * h + 0.5 * up.max()
        rest_px = (float(rest_x), float(rest_y))
    rest_x, rest_y = float(rest_px[0]), float(rest_px[1])
    pivot = (rest_x, rest_y - s * L)

    R_ball = 0.5 * o.ball_diameter * s
    r_point = 0.5 * o.point_diameter * s
    bg = make_background((w, h), o.background, seed=o.seed)
    if o.optical_blur > 0:
        bg = cv2.GaussianBlur(bg, (0, 0), o.optical_blur)
    cv2.setRNGSeed(int(o.seed) + 1)  # cv2.randn draws from OpenCV's generator
    rng = np.random.default_rng(o.seed + 1)

    writer = FrameWriter(path, o.codec, fps, (w, h), variable=o.frame_times is not None, rotation=o.rotation, crf=o.crf)
    levels = [float(o.ball_level)] if o.ball_color is None else [float(c) for c in o.ball_color]
    colour = o.ball_color is not None
    n_sub = max(1, int(o.subframes)) if o.exposure > 0 else 1
    offsets = (np.arange(n_sub) + 0.5) / n_sub - 0.5 if n_sub > 1 else np.zeros(1)
    offsets = offsets * (float(o.exposure) / fps)
    margin = int(math.ceil(R_ball + 3 * o.optical_blur + 3))
    # Sensor noise: a bank of independent Gaussian fields, each larger than the frame; a
    # frame takes one of them at a random offset (a view, no copy): white noise shifted by
    # whole pixels is a fresh draw for every pixel, at a fraction of the cost of drawing it.
    pad = 64
    bank = []
    if o.noise > 0:
        for _ in range(16):
            buf = np.empty((h + pad, w + pad), np.float32)
            cv2.randn(buf, 0.0, float(o.noise))  # type: ignore[call-overload]  # OpenCV takes Scalars (its stubs do not say)
            bank.append(buf)
    frame = np.empty((h, w), np.float32)
    img = np.empty((h, w), np.uint8)
    frame3 = np.empty((h, w, 3), np.float32) if colour else None
    if colour:
        bg3 = np.repeat(bg[:, :, None], 3, axis=2)
    # the encoder runs in a thread (cv2 releases the GIL) while the next frame is drawn
    frames_q: queue.Queue = queue.Queue(maxsize=8)
    write_error: list[BaseException] = []

    def _writer_loop() -> None:
        while True:
            item = frames_q.get()
            if item is None:
                return
            try:
                writer.write(*item)
            except BaseException as exc:  # pragma: no cover - reported below
                write_error.append(exc)

    def _box(cxs: np.ndarray, cys: np.ndarray):
        """The ball's bounding box over the exposure (clipped to the frame) and its pixel coordinates."""
        x0, x1 = max(0, int(math.floor(cxs.min())) - margin), min(w, int(math.ceil(cxs.max())) + margin + 1)
        y0, y1 = max(0, int(math.floor(cys.min())) - margin), min(h, int(math.ceil(cys.max())) + margin + 1)
        return x0, x1, y0, y1, np.arange(x0, x1, dtype=np.float32)[None, :], np.arange(y0, y1, dtype=np.float32)[:, None]

    def _cover(xx: np.ndarray, yy: np.ndarray, cx: float, cy: float):
        """Squared distance to the ball's centre, and the pixels' coverage by the ball and by its point (or ``None``)."""
        d2 = (xx - np.float32(cx)) ** 2 + (yy - np.float32(cy)) ** 2
        d = np.sqrt(d2)
        cov_p = np.clip(np.float32(r_point + 0.5) - d, 0.0, 1.0) if r_point > 0 else None
        return d2, np.clip(np.float32(R_ball + 0.5) - d, 0.0, 1.0), cov_p

    hl_sigma = 0.12 * R_ball
    hl_off = (-0.3 * R_ball, -0.35 * R_ball)

    def _compose(tk: float, cxs: np.ndarray, cys: np.ndarray) -> np.ndarray:
        """Any knob on: colour, highlight, flicker, occluders (the gray default path is below)."""
        base = bg3 if colour else bg
        out = frame if frame3 is None else frame3  # frame3: the colour frame, made when colour is on
        np.copyto(out, base)
        x0, x1, y0, y1, xx, yy = _box(cxs, cys)
        if x1 > x0 and y1 > y0:
            pb = base[y0:y1, x0:x1]
            acc: np.ndarray = np.zeros(pb.shape, np.float32)
            for cx, cy in zip(cxs, cys, strict=False):
                d2, cov_b, cov_p = _cover(xx, yy, cx, cy)
                shade = 1.0 - np.float32(o.shading * inv_r2) * d2
                spot = None
                if o.highlight > 0:
                    s2 = (xx - np.float32(cx + hl_off[0])) ** 2 + (yy - np.float32(cy + hl_off[1])) ** 2
                    spot = np.float32(o.highlight) * np.exp(s2 * np.float32(-0.5 / hl_sigma**2))
                for c, level in enumerate(levels):
                    inner = np.float32(level) * shade
                    if spot is not None:
                        inner = inner + spot
                    if cov_p is not None:
                        inner += cov_p * (np.float32(o.point_level) - inner)
                    if colour:
                        acc[:, :, c] += cov_b * (inner - pb[:, :, c])
                    else:
                        acc += cov_b * (inner - pb)
            acc *= np.float32(1.0 / len(cxs))
            if o.optical_blur > 0:
                acc = cv2.GaussianBlur(acc, (0, 0), o.optical_blur)
            out[y0:y1, x0:x1] += acc
        for ox0, oy0, ox1, oy1, level in o.occluders:
            out[max(0, int(oy0)) : max(0, int(oy1)), max(0, int(ox0)) : max(0, int(ox1))] = float(level)
        if o.flicker is not None:
            amp, freq, *rest = o.flicker
            phase = float(rest[0]) if rest else 0.7
            gain = 1.0 + float(amp) * float(np.mean(np.sin(2 * np.pi * float(freq) * (tk + offsets) + phase)))
            out *= np.float32(gain)
        if bank:
            nb = bank[int(rng.integers(len(bank)))]
            oy, ox = (int(v) for v in rng.integers(0, pad, size=2))
            if colour:
                for c in range(3):
                    out[:, :, c] += nb[(oy + 7 * c) % pad : (oy + 7 * c) % pad + h, ox : ox + w]
            else:
                out += nb[oy : oy + h, ox : ox + w]
        out += 0.5
        np.clip(out, 0.0, 255.0, out=out)
        u8 = out.astype(np.uint8)
        return u8 if colour else cv2.cvtColor(u8, cv2.COLOR_GRAY2BGR)

    worker = threading.Thread(target=_writer_loop, daemon=True)
    worker.start()
    inv_r2 = 1.0 / (R_ball * R_ball)
    try:
        for k, tk in enumerate(t_frames):
            if progress is not None:
                progress(k, n_frames)
            dx, up = position(tk + offsets)
            cxs = rest_x + dx
            cys = rest_y - up
            if colour or o.highlight > 0 or o.flicker is not None or o.occluders:
                frames_q.put((_compose(tk, cxs, cys), tk))
                if write_error:
                    break
                continue
            if bank:
                nb = bank[int(rng.integers(len(bank)))]
                oy, ox = (int(v) for v in rng.integers(0, pad, size=2))
                cv2.add(bg, nb[oy : oy + h, ox : ox + w], frame)
            else:
                np.copyto(frame, bg)
            x0, x1, y0, y1, xx, yy = _box(cxs, cys)
            if x1 > x0 and y1 > y0:
                patch_bg = bg[y0:y1, x0:x1]
                acc = np.zeros_like(patch_bg)
                for cx, cy in zip(cxs, cys, strict=False):
                    d2, cov_b, cov_p = _cover(xx, yy, cx, cy)
                    inner = np.float32(o.ball_level) * (1.0 - np.float32(o.shading * inv_r2) * d2)
                    if cov_p is not None:
                        inner += cov_p * (np.float32(o.point_level) - inner)
                    acc += cov_b * (inner - patch_bg)
                acc *= np.float32(1.0 / len(cxs))
                acc += patch_bg
                if o.optical_blur > 0:
                    acc = cv2.GaussianBlur(acc, (0, 0), o.optical_blur)
                frame[y0:y1, x0:x1] += acc - patch_bg
            np.add(frame, 0.5, out=frame)
            np.clip(frame, 0.0, 255.0, out=frame)
            img[...] = frame
            frames_q.put((cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), tk))
            if write_error:
                break
    finally:
        frames_q.put(None)
        worker.join()
        writer.close()
    if progress is not None and not write_error:
        progress(n_frames, n_frames)
    if write_error:
        raise ValueError(f"writing {os.fspath(path)!r} failed: {write_error[0]}")
    dx_true, up_true = position(t_frames)
    xs_true = rest_x + dx_true
    ys_true = rest_y - up_true
    return RenderedVideo(
        path=os.fspath(path),
        n_frames=n_frames,
        fps=fps,
        resolution=(w, h),
        scale_px_per_m=s,
        length=L,
        rest_px=(rest_x, rest_y),
        pivot_px=pivot,
        t=t_frames,
        theta=np.interp(t_frames, t_rec, th_rec),
        x_px=xs_true,
        y_px=ys_true,
    )
