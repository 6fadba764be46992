"""Rods, visible pivots and large swings (issue #25): a rod pendulum drawn with plain OpenCV.

The clips are drawn frame by frame from the exact pendulum equation (scipy), as a
matplotlib animation of a rod pendulum looks: a black bob on a rod from a pivot dot of the
same colour and size, on a white background, antialiased at sub-pixel positions, written as
MPEG-4 (OpenCV's ``VideoWriter``). The tracker gets no hints.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.special import ellipk

from tbexp.sources.video import track_video
from tbexp.sources.video._rod import bob_on_rod
from tbexp.sources.video.detect import Detection
from tbexp.sources.video.geometry import fit_arc, over_the_top

FPS = 60.0
W, H = 640, 480
PIVOT = (320.0, 230.0)
ARM = 150.0
BOB_D = 24.0
OMEGA0 = 2 * math.pi / 1.0  # small-amplitude angular frequency (rad/s): T0 = 1 s


def _pendulum(theta0: float, omega_start: float, n: int, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """θ(t) (rad, unwrapped) at the frame times of θ'' = −ω0² sin θ − γ θ'."""
    t = np.arange(n) / FPS
    sol = solve_ivp(lambda _, s: [s[1], -OMEGA0**2 * math.sin(s[0]) - damping * s[1]], (0, t[-1]), [theta0, omega_start],
                    t_eval=t, rtol=1e-10, atol=1e-12, method="DOP853")
    return t, sol.y[0]


def _draw_clip(path, theta: np.ndarray, rod_px: int = 3) -> None:
    """The rod pendulum at each angle: pivot dot, rod (``rod_px`` wide) and bob, all black, the dot the bob's size."""
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (W, H))
    s = 16  # sub-pixel drawing (4 fractional bits)
    r = int(round(0.5 * BOB_D * s))
    p = (int(round(PIVOT[0] * s)), int(round(PIVOT[1] * s)))
    for th in theta:
        img = np.full((H, W, 3), 255, np.uint8)
        b = (int(round((PIVOT[0] + ARM * math.sin(th)) * s)), int(round((PIVOT[1] + ARM * math.cos(th)) * s)))
        cv2.line(img, p, b, (0, 0, 0), rod_px, cv2.LINE_AA, 4)
        cv2.circle(img, p, r, (0, 0, 0), -1, cv2.LINE_AA, 4)
        cv2.circle(img, b, r, (0, 0, 0), -1, cv2.LINE_AA, 4)
        wr.write(img)
    wr.release()


def _angle_rms_deg(rec, theta_true: np.ndarray) -> float:
    first = rec.meta["quality"]["first_frame"]
    th = np.asarray(rec.theta)
    return float(np.degrees(np.sqrt(np.mean((th - theta_true[first : first + th.size]) ** 2))))


def test_rod_pendulum_at_120_deg_with_a_pivot_dot_tracks_angle_and_period(tmp_path):
    theta0 = math.radians(120.0)
    t, theta = _pendulum(theta0, 0.0, int(5.2 * FPS * 1.7))
    path = tmp_path / "rod120.mp4"
    _draw_clip(path, theta)
    rec = track_video(path, figures=False)
    period_true = 4 * float(ellipk(math.sin(0.5 * theta0) ** 2)) / OMEGA0  # exact: 1.373 s at ±120° (1 s small)
    assert rec.meta["quality"]["interpolated_frames"] == 0
    assert rec.meta["pivot_px"] == pytest.approx(PIVOT, abs=0.5)
    assert rec.meta["arm_px"] == pytest.approx(ARM, abs=0.5)
    assert _angle_rms_deg(rec, theta) < 0.3
    assert rec.meta["period"] == pytest.approx(period_true, rel=2e-3)
    assert rec.meta["quality"]["full_rotations"] == 0


def test_thick_rod_template_turns_with_the_rod(tmp_path):
    # a rod a third of the bob's width: the template's stub of it points elsewhere at each
    # angle; turned with the rod the angle is 0.035° rms, the template as cut gives 0.09°
    theta0 = math.radians(120.0)
    t, theta = _pendulum(theta0, 0.0, int(5.2 * FPS * 1.7))
    path = tmp_path / "thick.mp4"
    _draw_clip(path, theta, rod_px=8)
    rec = track_video(path, figures=False)
    assert rec.meta["quality"]["interpolated_frames"] == 0
    assert _angle_rms_deg(rec, theta) < 0.06


def test_full_rotations_are_reported_with_the_angle_unwrapped(tmp_path):
    # started at the bottom fast enough to go over the top twice, then damped into a swing
    t, theta = _pendulum(0.0, 2.3 * OMEGA0, int(6 * FPS), damping=0.25)
    tops_true = over_the_top(theta)
    assert tops_true.size == 2  # the drawn truth: two passes over the top
    path = tmp_path / "rotation.mp4"
    _draw_clip(path, theta)
    # a level camera: the rest straight below the pivot (the swing's centre, from its few
    # strongly damped swings, is not the subject here)
    rec = track_video(path, figures=False, rest="vertical")
    q = rec.meta["quality"]
    assert q["interpolated_frames"] == 0
    assert q["full_rotations"] == 2
    first = q["first_frame"]
    assert q["full_rotation_frames"] == pytest.approx((tops_true + 1).tolist(), abs=1)
    assert float(np.max(rec.theta)) > 4 * math.pi  # unwrapped: past two turns
    assert _angle_rms_deg(rec, theta) < 0.3
    assert rec.meta["pivot_px"] == pytest.approx(PIVOT, abs=0.5)
    assert first <= 5


def test_bob_on_rod_moves_the_start_from_the_blob_centre_to_the_bob():
    # the background model's blob of a bob with its rod: its centre lies on the rod
    img = np.full((H, W), 255, np.uint8)
    bob = (200.0, 300.0)
    cv2.line(img, (320 * 16, 230 * 16), (int(bob[0] * 16), int(bob[1] * 16)), 0, 3, cv2.LINE_AA, 4)
    cv2.circle(img, (int(bob[0] * 16), int(bob[1] * 16)), int(0.5 * BOB_D * 16), 0, -1, cv2.LINE_AA, 4)
    bg = np.full((H // 2, W // 2), 128.0, np.float32)  # reduced by 2, brightness-normalised: the empty wall
    det = Detection(frame=0, x=240.0, y=280.0, size=50.0, positions=(), background=bg, factor=2, changed_fraction=0.01)
    got = bob_on_rod(img, det)
    assert (got.x, got.y) == pytest.approx(bob, abs=1.0)
    assert got.size == pytest.approx(BOB_D, abs=3.0)


def test_bob_on_rod_keeps_a_round_bob_as_detected():
    img = np.full((H, W), 255, np.uint8)
    cv2.circle(img, (200 * 16, 300 * 16), int(0.5 * BOB_D * 16), 0, -1, cv2.LINE_AA, 4)
    bg = np.full((H // 2, W // 2), 128.0, np.float32)
    det = Detection(frame=0, x=200.2, y=299.9, size=24.5, positions=(), background=bg, factor=2, changed_fraction=0.01)
    assert bob_on_rod(img, det) is det


def test_fit_arc_of_a_swing_past_the_horizontal_finds_the_pivot():
    th = np.radians(np.linspace(-150, 150, 400))
    fit = fit_arc(PIVOT[0] + ARM * np.sin(th), PIVOT[1] + ARM * np.cos(th))
    assert fit.pivot == pytest.approx(PIVOT, abs=1e-6)
    assert fit.radius == pytest.approx(ARM, abs=1e-6)


def test_fit_arc_rejects_a_large_arc_that_never_passes_below_the_pivot():
    th = np.radians(np.linspace(110, 250, 400))  # over the top only: a standing, not a hanging pendulum
    with pytest.raises(ValueError, match="never passes below"):
        fit_arc(PIVOT[0] + ARM * np.sin(th), PIVOT[1] + ARM * np.cos(th))


def test_predictor_runs_along_the_circle_once_the_arc_fixes_the_pivot():
    from tbexp.sources.video._rod import PivotEstimate
    from tbexp.sources.video._trajectory import predict

    # a bob 150 px from its pivot, 0.2 rad a frame (a fast, strongly curved path)
    th = 0.2 * np.arange(40) - 2.0
    x, y = PIVOT[0] + ARM * np.sin(th), PIVOT[1] + ARM * np.cos(th)
    est = PivotEstimate()
    for a, b in zip(x[:30], y[:30], strict=True):
        est.add(a, b)
    assert est.centre == pytest.approx(PIVOT, abs=1e-6)
    hist = [(k, x[k], y[k]) for k in (27, 28, 29)]
    on_circle = est.predict(hist, 30)
    straight = predict(hist, 30)
    assert math.hypot(on_circle[0] - x[30], on_circle[1] - y[30]) < 1e-6
    assert math.hypot(straight[0] - x[30], straight[1] - y[30]) > 1.0  # the chord's error the circle avoids


def test_a_clip_that_ends_rotating_reports_the_revolution_time(tmp_path):
    from scipy.integrate import quad

    omega_start = 2.5 * OMEGA0  # over the top every revolution, undamped
    t, theta = _pendulum(0.0, omega_start, int(4 * FPS))
    path = tmp_path / "revolving.mp4"
    _draw_clip(path, theta)
    rec = track_video(path, figures=False, rest="vertical")
    # the exact revolution time: θ'² = ω_s² − 2 ω0² (1 − cos θ)
    t_rev = quad(lambda a: 1 / math.sqrt(omega_start**2 - 2 * OMEGA0**2 * (1 - math.cos(a))), 0, 2 * math.pi)[0]
    q = rec.meta["quality"]
    assert q["full_rotations"] == over_the_top(theta).size == 8
    assert q["period_kind"] == "revolution"
    assert rec.meta["period"] == pytest.approx(t_rev, rel=1e-4)
    assert _angle_rms_deg(rec, theta) < 0.1


def test_bob_on_rod_finds_a_small_bob_at_full_resolution():
    # an 8 px bob on a 2 px rod: 4 px and a fraction of a px in the detection's reduced frame
    img = np.full((H, W), 255, np.uint8)
    bob = (450.0, 155.0)
    cv2.line(img, (320 * 16, 230 * 16), (int(bob[0] * 16), int(bob[1] * 16)), 0, 2, cv2.LINE_AA, 4)
    cv2.circle(img, (int(bob[0] * 16), int(bob[1] * 16)), 4 * 16, 0, -1, cv2.LINE_AA, 4)
    bg = np.full((H // 2, W // 2), 128.0, np.float32)
    det = Detection(frame=0, x=393.0, y=188.0, size=29.0, positions=(), background=bg, factor=2, changed_fraction=0.01)
    got = bob_on_rod(img, det)
    assert (got.x, got.y) == pytest.approx(bob, abs=1.0)
    assert got.size == pytest.approx(8.0, abs=2.0)
