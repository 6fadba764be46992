"""``method="auto"`` on a phone-like clip drawn with plain OpenCV, independent of tbexp's renderer.

Issue 12: the tracker is checked on real recordings (a red ball on a string in front of a
white wall, 640×352 at 30 fps, the pivot out of the frame). This generator draws what such
a clip holds and the renderer does not: vignetting, a door frame and a shelf (static
clutter), the dark string from the pivot to the ball, the ball's shadow on the wall beside
it, a specular highlight, motion blur as the union of three positions over the exposure,
brightness flicker, sensor noise and mp4v compression. At the lowest point the ball dips
4 px below the frame's bottom edge (partly out of view), as in real clips; a second
variant keeps it in view. The truth is the drawn θ(t).

Before the silhouette refinement (tbexp 2026-12-16) the tracker was 0.70° rms off on the
10 s version of the clipped clip (the shadow merged into the bob's template and the
smeared, cut bob); the assertions are the issue's ≤ 0.3° rms at 30 fps.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tbexp.sources import track_video
from tbexp.sources.video.locate import silhouette_centre


def draw_clip(path, *, seconds=4.0, pivot_y=-560.0, arm=900.0, string=True, shadow=True, blur=True,
              highlight=True, flicker=True, seed=1):
    """Write the clip; return θ (rad) per frame. Pivot (330, pivot_y) px, 12° amplitude, 0.5 Hz."""
    w, h, fps, px = 640, 352, 30.0, 330.0
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    wall = (235 - 25 * ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / (w * w / 2)).astype(np.float32)
    wall += rng.normal(0, 2, (h, w)).astype(np.float32)
    bg = np.dstack([wall * 0.97, wall * 0.99, wall]).clip(0, 255)
    cv2.rectangle(bg, (20, 40), (80, 340), (120, 110, 100), -1)  # door frame
    cv2.line(bg, (500, 250), (640, 250), (90, 90, 90), 4)  # shelf
    a0, lam = math.radians(12), 0.05
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    theta = []
    for i in range(int(seconds * fps)):
        t = i / fps
        th = a0 * math.exp(-lam * t) * math.cos(math.pi * t)
        bx, by = px + arm * math.sin(th), pivot_y + arm * math.cos(th)
        theta.append(th)
        f = bg.copy()
        if string:
            cv2.line(f, (int(px), int(pivot_y)), (int(bx), int(by)), (40, 40, 40), 1, cv2.LINE_AA)
        if shadow:
            cv2.circle(f, (int(bx + 18), int(by + 10)), 16, (170, 170, 175), -1, cv2.LINE_AA)
        for k in (-1, 0, 1) if blur else (0,):
            thk = th + k * 0.3 * (-a0 * math.pi * math.sin(math.pi * t)) / fps
            bxk, byk = px + arm * math.sin(thk), pivot_y + arm * math.cos(thk)
            cv2.circle(f, (int(round(bxk * 4)), int(round(byk * 4))), 64, (30, 30, 200), -1, cv2.LINE_AA, shift=2)
        if highlight:
            cv2.circle(f, (int(bx - 5), int(by - 5)), 4, (230, 230, 255), -1, cv2.LINE_AA)
        gain = 1 + 0.02 * rng.normal() if flicker else 1.0
        vw.write((f * gain + rng.normal(0, 3, f.shape)).clip(0, 255).astype(np.uint8))
    vw.release()
    return np.asarray(theta)


def _errors(rec, theta):
    frames = np.round(rec.t * 30.0).astype(int)
    return np.degrees(rec.theta - theta[frames])


@pytest.fixture(scope="module", params=[-560.0, -570.0], ids=["ball-dips-out-of-frame", "ball-in-view"])
def phone_clip(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("realistic") / "clip.mp4"
    theta = draw_clip(path, pivot_y=request.param)
    return request.param, theta, track_video(path)


def test_phone_like_clip_angle_rms_within_0p3_deg(phone_clip):
    pivot_y, theta, rec = phone_clip
    err = _errors(rec, theta)
    rms = float(np.sqrt(np.mean(err**2)))
    print(f"pivot_y {pivot_y}: rms {rms:.3f} deg, max {np.abs(err).max():.3f}, arm {rec.meta['arm_px']:.1f} px")
    assert rms <= 0.3
    assert rec.meta["quality"]["interpolated_frames"] == 0


def test_phone_like_clip_arm_and_pivot_from_the_circle_fit(phone_clip):
    pivot_y, _, rec = phone_clip
    assert rec.meta["arm_px"] == pytest.approx(900.0, rel=0.05)
    assert rec.meta["pivot_px"][0] == pytest.approx(330.0, abs=3.0)


def _disc(cx, cy, r=12.0, n=61, inside=60.0, outside=220.0):
    """A dark disc on a bright background, its outline anti-aliased (8×8 samples per pixel)."""
    yy, xx = (np.mgrid[0 : 8 * n, 0 : 8 * n] + 0.5) / 8.0 - 0.5
    cover = (((xx - cx) ** 2 + (yy - cy) ** 2) <= r * r).reshape(n, 8, n, 8).mean(axis=(1, 3))
    return (outside + (inside - outside) * cover).astype(np.float32)


def test_silhouette_centre_ignores_a_string_and_a_highlight():
    img = _disc(31.5, 28.0)
    cv2.line(img, (31, 0), (31, 28), 20.0, 1)  # the string from above
    cv2.circle(img, (27, 24), 3, 250.0, -1)  # the highlight
    c = silhouette_centre(img)
    assert (c.x, c.y) == (pytest.approx(31.5, abs=0.05), pytest.approx(28.0, abs=0.05))


def test_a_fainter_shadow_beside_the_bob_moves_its_centre_by_under_0p25_px():
    shadow = _disc(48.0, 40.0, inside=170.0)
    img = np.minimum(shadow, _disc(30.0, 30.0))
    c = silhouette_centre(img)
    # only the outline's partial pixels on the shadow's side weigh more; the darkness centroid
    # of the whole picture lies 2 px towards the shadow
    dark = 220.0 - img
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    assert float((dark * xx).sum() / dark.sum()) > 32.0
    assert math.hypot(c.x - 30.0, c.y - 30.0) < 0.25


def test_silhouette_centre_of_a_bob_cut_by_the_image_edge():
    whole = silhouette_centre(_disc(30.0, 40.3))
    cut = _disc(30.0, 40.3)[:48]  # 4.7 px of the disc lie below the image
    c = silhouette_centre(cut, cut=(False, False, False, True), half_extent=whole.half_extent)
    plain = silhouette_centre(cut)
    assert c.y == pytest.approx(whole.y, abs=0.1)
    assert plain.y < whole.y - 0.5  # without the cut handled, the centre is pulled into the image


def test_silhouette_centre_of_a_smeared_bob_is_its_middle():
    img = np.minimum.reduce([_disc(24.0 + s, 30.0) for s in (0.0, 6.0, 12.0)])
    c = silhouette_centre(img)
    assert (c.x, c.y) == (pytest.approx(30.0, abs=0.05), pytest.approx(30.0, abs=0.05))
