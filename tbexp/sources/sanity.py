"""Sanity checks on measured records (video, csv) against the case's model.

Two mistakes give silently wrong physics, and both are caught here:

- **a wrong frame rate** (a 30 fps clip declared as 240 fps, slow-motion footage stored at
  a playback rate): the observed swing frequency is compared with the model's at the
  record's amplitude (a short noise-free simulation of the same release, so that impacts
  on a barrier, which raise the frequency, are accounted for). Off by more than
  ``tolerance`` → :class:`~tbexp.sources.errors.FrameRateError`: "frame rate wrong? the
  pendulum swings at 8.0× ω0 …";
- **a record that ends before the motion settled**: the last period's amplitude is
  compared with the largest; if the pendulum still moves, the bias this truncation puts on
  the bandwidth is estimated with the model (the bandwidth of the simulated release cut at
  the record's length against the full one) and reported (a warning, or a failure with
  ``unsettled="fail"``).

The numbers go into the record's ``meta["info"]`` (numbers only), which the study runner
copies into the test's info, so they reach the test's MLflow run as metrics.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..record import Record
from .errors import FrameRateError, SourceError
from .video.geometry import oscillation_period

__all__ = ["SanityReport", "check_measured", "observed_period"]


@dataclass(frozen=True)
class SanityReport:
    """What the checks found.

    Attributes
    ----------
    omega_observed, omega_expected:
        Swing frequency of the record and of the model at its amplitude (rad/s).
    ratio_to_omega0:
        ``omega_observed / ω0``.
    ratio_to_expected:
        ``omega_observed / omega_expected`` (1 when the frame rate is right).
    settled:
        The motion has died out by the record's end.
    end_amplitude_ratio:
        Last period's amplitude over the largest.
    bandwidth_bias:
        Estimated relative bias of the bandwidth from ending the record early (0 if settled).
    """

    omega_observed: float
    omega_expected: float
    ratio_to_omega0: float
    ratio_to_expected: float
    settled: bool
    end_amplitude_ratio: float
    bandwidth_bias: float

    def info(self) -> dict[str, float]:
        """The numbers for the test's info (MLflow metrics)."""
        return {
            "sanity_omega_observed": self.omega_observed,
            "sanity_omega_expected": self.omega_expected,
            "sanity_frequency_ratio": self.ratio_to_expected,
            "sanity_ratio_to_omega0": self.ratio_to_omega0,
            "sanity_settled": float(self.settled),
            "sanity_end_amplitude_ratio": self.end_amplitude_ratio,
            "sanity_bandwidth_bias": self.bandwidth_bias,
        }


def observed_period(t: np.ndarray, theta: np.ndarray, n_periods: int | None = None) -> tuple[float, int]:
    """Swing period from the upward crossings of the rest line (the record's last tenth).

    The hysteresis is 3 % of the swing's range plus five times the sample noise, so that
    noise about the rest point makes no crossings. With ``n_periods`` only the first
    periods after the release are used (a decaying swing with impacts slows down).

    Examples
    --------
    >>> t = np.arange(0, 20, 1 / 240)
    >>> round(observed_period(t, 0.1 * np.exp(-t / 9) * np.cos(2.8 * t))[0], 2)  # 2π/2.8 = 2.244
    2.24
    """
    t = np.asarray(t, float)
    th = np.asarray(theta, float)
    centre = float(np.median(th[-max(3, th.size // 10):]))
    noise = 1.4826 * float(np.median(np.abs(np.diff(th, 2)))) / math.sqrt(6)
    h = 0.03 * float(np.nanmax(th) - np.nanmin(th)) + 5 * noise
    if n_periods is None:
        return oscillation_period(t, th - centre, hysteresis=h)
    # the first n periods: cut the record after the (n + 1)-th upward crossing
    x = th - centre
    end = t.size
    count, state = 0, 0
    for k in range(1, x.size):
        if x[k] < -h:
            state = -1
        elif x[k] > h and state == -1:
            state, count = 1, count + 1
            if count == n_periods + 1:
                end = k + 1
                break
    return oscillation_period(t[:end], x[:end], hysteresis=h)


def check_measured(
    rec: Record,
    model: Any,
    *,
    path: str | None = None,
    tolerance: float = 0.25,
    unsettled: str = "warn",
    end_ratio: float = 0.05,
) -> SanityReport:
    """Check a measured record's frame rate and settling against the case's model.

    Parameters
    ----------
    rec:
        The measured record (released from rest at ``rec.theta[0]``).
    model:
        The case's :class:`~tbexp.model.pendulum.PendulumModel`.
    path:
        The file, for the messages.
    tolerance:
        Largest relative difference between the observed and the expected frequency.
    unsettled:
        ``"warn"`` (a warning, the test goes on), ``"fail"`` (a SourceError) or ``"ignore"``.
    end_ratio:
        The motion counts as settled when the last period's amplitude is below this
        fraction of the largest.

    Returns
    -------
    SanityReport

    Raises
    ------
    FrameRateError
        The frequency is off: "frame rate wrong? the pendulum swings at 8.0× ω0 …".
    SourceError
        ``unsettled="fail"`` and the record ends before the motion settled.
    """
    from ..model.simulate import simulate
    from ..signal import time_bandwidth

    t = np.asarray(rec.t, float)
    th = np.asarray(rec.theta, float)
    w0 = float(model.omega0)
    theta0 = abs(float(th[0]))
    t_nat = 2 * math.pi / w0
    period, n_per = observed_period(t, th, 3)
    if n_per < 1 or theta0 <= 0:
        raise SourceError("less than one full swing in the record: cannot check its frame rate against the model",
                          path=path)
    w_obs = 2 * math.pi / period
    sim = simulate(model, math.degrees(theta0), duration=max(60.0, 10 * t_nat), settle=1.0, rate=240.0)
    p_sim, n_sim = observed_period(sim.t, sim.theta, min(3, n_per))
    w_exp = 2 * math.pi / p_sim if n_sim >= 1 else w0
    ratio = w_obs / w_exp
    if abs(ratio - 1.0) > tolerance:
        raise FrameRateError(
            f"frame rate wrong? the pendulum swings at {w_obs / w0:.1f}× ω0 ({w_obs:.3f} rad/s observed, "
            f"ω0 = {w0:.4g} rad/s; the model swings at {w_exp / w0:.2f}× ω0 at {math.degrees(theta0):.2g}°): "
            f"the time axis is off by {ratio:.2f}×; check the sidecar's or source.fps, or set confirm_fps for "
            "slow-motion footage", path=path)

    # settling: the last period's amplitude against the largest
    n_last = max(3, int(round(period * rec.rate)))
    centre = float(np.median(th[-n_last:]))
    amp_end = 0.5 * float(np.ptp(th[-n_last:]))
    amp_max = float(np.max(np.abs(th - centre)))
    r_end = amp_end / amp_max if amp_max > 0 else 0.0
    settled = r_end <= end_ratio
    bias = 0.0
    if not settled and unsettled != "ignore":
        full = simulate(model, math.degrees(theta0), duration=600.0, settle=2.0, rate=240.0)
        cut = full.t <= t[-1] - t[0]
        try:
            bw_cut = time_bandwidth(full.t[cut], full.omega[cut]).bandwidth
            bw_full = time_bandwidth(full.t, full.omega).bandwidth
            bias = float(bw_cut / bw_full - 1.0)
        except (ValueError, ArithmeticError):
            bias = float("nan")
        msg = (f"the record ends before the motion settled (the last swing is {100 * r_end:.0f} % of the largest, "
               f"{t[-1] - t[0]:.1f} s recorded): the bandwidth is biased by about {100 * bias:+.0f} % "
               "(estimated with the case model); record until the pendulum is at rest")
        if unsettled == "fail":
            raise SourceError(msg, path=path)
        warnings.warn(f"{path}: {msg}" if path else msg, stacklevel=2)
    return SanityReport(w_obs, w_exp, w_obs / w0, ratio, settled, r_end, bias)
