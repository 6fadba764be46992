"""The scene of a synthetic video: backgrounds and ready-made bobs (see :mod:`.render`)."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

__all__ = ["BALLS", "make_background"]

#: Ready-made bobs (keyword arguments of :func:`render_video`).
BALLS: dict[str, dict[str, Any]] = {
    "white": {"ball_level": 235.0, "point_diameter": 0.006},
    "steel": {"ball_level": 150.0, "shading": 0.55, "highlight": 140.0, "point_diameter": 0.0},
    "red": {"ball_color": (40.0, 35.0, 200.0), "shading": 0.3, "highlight": 40.0, "point_diameter": 0.0},
}


def make_background(resolution: tuple[int, int], kind: str | float = "texture", *, seed: int = 0) -> np.ndarray:
    """A static background (float32, gray levels).

    Parameters
    ----------
    resolution:
        ``(width, height)``.
    kind:
        ``"texture"`` (vertical gradient plus smooth random texture and a few darker
        vertical stripes, 50–150 gray levels), ``"clutter"`` (the texture with a dark
        barrier block, two magnets and a stand in view), ``"wall"`` (a white wall, lit
        unevenly), ``"gradient"`` or a constant gray level.
    seed:
        Random seed of the texture.
    """
    w, h = int(resolution[0]), int(resolution[1])
    if isinstance(kind, (int, float)):
        return np.full((h, w), float(kind), np.float32)
    yy = np.linspace(0.0, 1.0, h, dtype=np.float32)[:, None]
    xx = np.linspace(0.0, 1.0, w, dtype=np.float32)[None, :]
    bg = 70.0 + 40.0 * yy + 15.0 * xx
    if kind == "gradient":
        return np.ascontiguousarray(np.broadcast_to(bg, (h, w)), dtype=np.float32)
    if kind == "wall":
        wall = 215.0 + 20.0 * xx - 15.0 * (yy - 0.5) ** 2
        return np.ascontiguousarray(np.broadcast_to(wall, (h, w)), dtype=np.float32)
    if kind == "clutter":
        img = make_background(resolution, "texture", seed=seed)
        rng = np.random.default_rng(seed + 100)
        for frac, level in ((0.62, 35.0), (0.3, 60.0)):  # a barrier block, a stand
            x0 = int(frac * w)
            img[int(0.55 * h):, x0 : x0 + max(4, w // 20)] = level
        for cx in (0.18, 0.85):  # two magnets (dark discs with a bright rim)
            c = (int(cx * w), int(0.8 * h))
            r = max(4, h // 14)
            cv2.circle(img, c, r + 2, 190.0, -1, cv2.LINE_AA)
            cv2.circle(img, c, r, 30.0, -1, cv2.LINE_AA)
        for _ in range(6):  # clutter: cables, labels
            p0 = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
            p1 = (int(rng.uniform(0, w)), int(rng.uniform(0, h)))
            cv2.line(img, p0, p1, float(rng.uniform(20, 230)), int(rng.integers(1, 4)), cv2.LINE_AA)
        return np.clip(img, 0, 255).astype(np.float32)
    if kind != "texture":
        raise ValueError(f"background must be 'texture', 'clutter', 'wall', 'gradient' or a gray level, got {kind!r}")
    rng = np.random.default_rng(seed)
    tex: np.ndarray = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 6.0)
    tex *= 12.0 / max(float(tex.std()), 1e-6)
    bg = bg + tex
    for _ in range(3):  # a few darker vertical stripes (a stand, a wall edge)
        stripe = rng.uniform(0, w)
        bg = bg - 20.0 * np.exp(-0.5 * ((np.arange(w)[None, :] - stripe) / rng.uniform(3, 15)) ** 2)
    return np.clip(bg, 0, 255).astype(np.float32)
