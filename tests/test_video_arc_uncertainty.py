"""The arm's uncertainty from the circle fit, and the warning for an arc too short to fix it."""

from __future__ import annotations

import numpy as np
import pytest

from tbexp.sources.video.geometry import fit_arc


def _arc(amp_deg, noise, rng, n=300, arm=900.0):
    th = np.radians(np.linspace(-amp_deg, amp_deg, n))
    return (330 + arm * np.sin(th) + rng.normal(0, noise, n), -560 + arm * np.cos(th) + rng.normal(0, noise, n))


def test_radius_sigma_matches_the_scatter_of_repeated_fits():
    rng = np.random.default_rng(7)
    fits = [fit_arc(*_arc(12.0, 0.2, rng)) for _ in range(200)]
    spread = float(np.std([f.radius for f in fits]))
    sigma = float(np.median([f.radius_sigma for f in fits]))
    assert sigma == pytest.approx(spread, rel=0.2)


def test_radius_bias_per_px_is_the_relative_arm_change_for_a_raised_bottom():
    rng = np.random.default_rng(0)
    x, y = _arc(12.0, 0.0, rng)
    fit = fit_arc(x, y)
    # the middle of the swing located 0.5 px too high, the ends right: a flatter arc
    bent = y - 0.5 * np.cos(np.pi * (x - 330) / np.ptp(x))
    changed = fit_arc(x, bent).radius / fit.radius - 1.0
    assert fit.radius_bias_per_px == pytest.approx(1.0 / fit.sagitta)
    assert abs(changed) == pytest.approx(0.5 * fit.radius_bias_per_px, rel=0.35)


def test_a_short_arc_gets_a_warning_naming_its_sagitta_and_the_scale_error():
    from tbexp.sources.video.api import short_arc_message

    rng = np.random.default_rng(1)
    short = fit_arc(*_arc(5.0, 0.0, rng))  # sagitta 3.4 px
    msg = short_arc_message(short, "clip.mp4")
    assert msg.startswith("clip.mp4: the arc is short (sagitta 3.4 px)")
    assert f"{50 / short.sagitta:.0f} %" in msg
    assert short_arc_message(fit_arc(*_arc(12.0, 0.0, rng)), "clip.mp4") is None  # sagitta 20 px
