"""The start of ``method="auto"``'s track (:mod:`.track`): the detection look and the bob's template.

- :func:`look`: the detection (:func:`~.detect.detect_bob`) at the clip's first frames, kept
  in the :class:`~.io.FramePass` for the track to replay;
- :func:`start`: the bob's template and mask cut from the frame of its detection, at the
  working scale, and whether the bob is darker than its surroundings.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ..errors import TrackLostError
from .detect import DETECT_FRAMES, DETECT_SECONDS_LONG, CameraMoves, Detection, LookFrames, SeveralMovers, detect_bob
from .io import FramePass, VideoInfo, to_gray
from .match import Matcher, reduce_block

__all__ = ["as_luma", "look", "start"]


def as_luma(frame: np.ndarray) -> np.ndarray:
    return frame if frame.ndim == 2 else to_gray(frame)


def start(luma: np.ndarray, det: Detection, f: int, side: int, mask_scale: float, path: str,
           k: int) -> tuple[Matcher, bool]:
    """The bob's template (and its mask) cut from the frame of its detection; whether the bob is darker than its surroundings."""
    h, w = luma.shape
    half = 0.5 * (side - 1)
    cx = int(round(det.x / f - 0.5 * (f - 1) / f))
    cy = int(round(det.y / f - 0.5 * (f - 1) / f))
    red = reduce_block(luma, f)
    x0, y0 = int(cx - half), int(cy - half)
    pad = max(0, -x0, -y0, x0 + side - red.shape[1], y0 + side - red.shape[0])
    if pad:
        red = cv2.copyMakeBorder(red, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    template = np.ascontiguousarray(red[y0 + pad : y0 + pad + side, x0 + pad : x0 + pad + side])
    if float(template.std()) < 1.0:
        raise TrackLostError("the moving object has no contrast in the luma (a colour the camera "
                            "records as gray as the background?)", path=path, frame=k)
    mask = np.zeros((side, side), np.float32)
    r_bob = 0.5 * det.size / f
    cv2.circle(mask, (side // 2, side // 2), int(round(mask_scale * r_bob)), 1.0, -1)
    # saturated pixels (a specular highlight) do not follow the lighting: leave them out
    sat = cv2.dilate((template >= 0.97 * float(luma.max())).astype(np.uint8), np.ones((3, 3), np.uint8))
    if sat.sum() < 0.3 * mask.sum():
        mask[sat > 0] = 0.0
    if float(template[mask > 0].std()) < max(3.0, 0.25 * float(template.std())):
        # a uniform bob: its inside says nothing about where it is, its outline does
        mask[:] = 0.0
        cv2.circle(mask, (side // 2, side // 2), int(math.ceil(r_bob + max(1.5 / f, 0.08 * r_bob))), 1.0, -1)
        if sat.sum() < 0.3 * mask.sum():
            mask[sat > 0] = 0.0
    inner = np.zeros((side, side), np.uint8)
    cv2.circle(inner, (side // 2, side // 2), max(1, int(0.6 * r_bob)), 1, -1)
    dark = float(np.median(template[inner > 0])) < float(np.median(np.concatenate(
        [template[0], template[-1], template[:, 0], template[:, -1]])))
    return Matcher(template, f, (h, w), mask if mask_scale > 0 else None), dark


def look(fp: FramePass, info: VideoInfo, n_detect: int, fb: int, start_px, bob: int | None = None) -> Detection:
    """The detection look (:func:`~.detect.detect_bob`) at the clip's first ``n_detect`` frames, kept in ``fp``.

    If nothing was seen moving in them, a longer look (:data:`~.detect.DETECT_SECONDS_LONG`).
    If several objects move, the camera moves, or the bob is named (``start_px``, ``bob``), a
    longer look that tells all the movers apart (their swings, arcs and periods:
    :mod:`._movers`), with twice the frames, registered on the static background.
    """
    fps = info.fps if math.isfinite(info.fps) else 30.0
    movers: bool | str = start_px is not None or bob is not None  # "camera": a look registered on the background
    n_long = int(min(max(n_detect + 1, round(DETECT_SECONDS_LONG * fps)), 4000))
    if movers:
        n_detect = n_long
    for attempt in range(3):  # a short look first; a longer one if nothing was seen moving, or several things
        n_look = 2 * DETECT_FRAMES if movers else DETECT_FRAMES
        step = max(1, n_detect // n_look)
        small = LookFrames(fb, sum(1 for k in range(n_detect) if k < 4 or k % step == 0))
        idx = []
        for k in range(n_detect):
            frame = fp.frame(k)
            if frame is None:
                break
            if k < 4 or k % step == 0:  # the first frames (where the track starts) and a sample
                small.add(as_luma(frame))
                idx.append(k)
        try:
            return detect_bob(small, idx, fb, path=fp.path, start_px=start_px, bob=bob, movers=movers)
        except (SeveralMovers, CameraMoves) as exc:
            if movers:
                raise
            movers, n_detect = ("camera" if isinstance(exc, CameraMoves) else True), n_long
        except TrackLostError as exc:
            if attempt or "no moving object" not in str(exc) or (0 < info.n_frames <= n_detect):
                raise
            n_detect = n_long
        finally:
            del small
    raise AssertionError("unreachable")  # pragma: no cover
