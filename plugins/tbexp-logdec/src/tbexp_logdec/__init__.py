"""Logarithmic decrement and Q factor from the envelope maxima (an example tbexp plugin)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tbexp.analyzers import AnalyzerError, AnalyzerResult, Metric, analyzer

__all__ = ["log_decrement", "LogDecrementParams", "fit_log_decrement"]


@dataclass(frozen=True)
class LogDecrementParams:
    max_peaks: int = 12  # fit over the first N maxima (the decay is not exponential under friction)

    def __post_init__(self):
        if self.max_peaks < 3:
            raise ValueError(f"max_peaks must be at least 3, got {self.max_peaks}")


def fit_log_decrement(peak_times: np.ndarray, peak_values: np.ndarray) -> tuple[float, float]:
    """Amplitude decay rate σ (1/s) and logarithmic decrement δ per period of |θ'| maxima.

    The maxima of |θ'| are half a period apart, so one period is twice their mean spacing;
    δ = σ · T and, for a lightly damped linear oscillator, σ = λ/2 and Q = π/δ.
    """
    t = np.asarray(peak_times, dtype=float)
    a = np.asarray(peak_values, dtype=float)
    if t.size < 3 or np.any(a <= 0):
        raise AnalyzerError(f"log_decrement: need at least 3 positive maxima, got {t.size}")
    sigma = -np.polyfit(t, np.log(a), 1)[0]
    period = 2.0 * float(np.mean(np.diff(t)))
    return float(sigma), float(sigma * period)


@analyzer(name="log_decrement", requires=("envelope",), params=LogDecrementParams, version="1", metrics=[
    Metric("log_decrement", "1", "logarithmic decrement δ per period of the envelope maxima"),
    Metric("amplitude_decay_rate", "1/s", "amplitude decay rate σ of the fitted maxima"),
    Metric("q_factor", "1", "quality factor Q = π/δ"),
])
def log_decrement(record, upstream, params):
    """Logarithmic decrement, amplitude decay rate and Q factor of the envelope maxima."""
    env = upstream["envelope"].arrays["envelope"]
    n = min(params.max_peaks, len(env.peak_times))
    sigma, delta = fit_log_decrement(env.peak_times[:n], env.peak_values[:n])
    q = math.pi / delta if delta > 0 else float("inf")
    if not math.isfinite(q):
        raise AnalyzerError("log_decrement: no decay over the fitted maxima (Q infinite)")
    return AnalyzerResult(metrics={"log_decrement": delta, "amplitude_decay_rate": sigma, "q_factor": q})
