"""Harmonic analyzers (paper appendix A1): wavelet spectrum, harmonic separation, decay rates, eq. (4).

They cost ~0.1–0.5 s per test (a CWT), so they are not in the default set: run them with
``analyzers=full`` or by listing them in ``analyzers.run``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import AnalyzerError, AnalyzerResult, FigureRequest, Metric, analyzer

__all__ = ["wavelet", "harmonics"]


@dataclass(frozen=True)
class WaveletParams:
    wavelet: str = "cmor1.5-1.0"  # complex Morlet cmorB-C: B bandwidth, C centre frequency
    fmin: float = 0.05  # Hz
    fmax: float = 20.0  # Hz
    voices_per_octave: int = 16

    def __post_init__(self):
        if not 0 < self.fmin < self.fmax:
            raise ValueError(f"need 0 < fmin < fmax, got {self.fmin}, {self.fmax}")
        if not self.wavelet.startswith("cmor"):
            raise ValueError(f"wavelet must be a complex Morlet 'cmorB-C', got {self.wavelet!r}")


@analyzer(name="wavelet", params=WaveletParams, version="1", metrics=[
    Metric("fundamental_frequency_start", "Hz", "fundamental's ridge frequency over the first tenth of the motion"),
    Metric("fundamental_frequency_end", "Hz", "fundamental's ridge frequency over the last tenth of the motion"),
])
def wavelet(record, upstream, params):
    """Normalised CWT magnitude of θ' and the fundamental's ridge (paper Fig. 3b, d, f)."""
    from ..signal import fundamental_ridge, wavelet_spectrum

    fmax = min(params.fmax, 0.45 / record.dt)
    spec = wavelet_spectrum(record.t, record.omega, wavelet=params.wavelet, fmin=params.fmin, fmax=fmax,
                            voices_per_octave=params.voices_per_octave)
    ridge = fundamental_ridge(spec)
    amp = np.nan_to_num(ridge.amplitude)
    live = np.isfinite(ridge.frequency) & (amp > 0.05 * amp.max())  # where the motion is
    f = ridge.frequency[live]
    if f.size == 0:
        raise AnalyzerError("wavelet: no fundamental ridge found")
    n = f.size
    early, late = f[: max(1, n // 10)], f[-max(1, n // 10):]

    return AnalyzerResult(
        metrics={
            "fundamental_frequency_start": float(np.median(early)),
            "fundamental_frequency_end": float(np.median(late)),
        },
        arrays={"spectrum": spec, "ridge": ridge},
        figures={"wavelet_spectrum": FigureRequest("tbexp.figures.analyzer_figures:wavelet_figure",
                                                    (record, spec, ridge))},
    )


@dataclass(frozen=True)
class HarmonicParams:
    n_harmonics: int = 2
    wavelet: str = "cmor8-1.0"  # high Q: separates the 2nd harmonic from the fundamental
    smoothing: float = 1.0  # s, Gaussian smoothing of ln<θ'_i>² before d/dt
    end_level: float = 0.01  # mean decay rates averaged until <θ'>² falls to this fraction of its max

    def __post_init__(self):
        if not 1 <= self.n_harmonics <= 10:
            raise ValueError(f"n_harmonics must be 1..10, got {self.n_harmonics}")
        if self.smoothing <= 0:
            raise ValueError(f"smoothing must be positive, got {self.smoothing}")


@analyzer(name="harmonics", requires=("envelope", "storage_time"), params=HarmonicParams, version="1", metrics=[
    Metric("reconstruction_error", "1", "relative rms error of θ' rebuilt from the separated harmonics"),
    Metric("mean_decay_rate", "1/s", "mean decay rate γ of the full signal after Δt"),
    Metric("eq4_harmonic_term", "(rad/s)²", "harmonic term Σα_i⁴E_i²Δω_i²/E_0² of eq. (4)"),
    Metric("eq4_interaction_term", "(rad/s)²", "interaction term of eq. (4)"),
    Metric("mean_decay_rate_h{k}", "1/s", "mean decay rate γ_k of harmonic k after Δt"),
    Metric("min_decay_rate_h{k}", "1/s", "smallest decay rate of harmonic k"),
    Metric("alpha_h{k}", "1", "weight α_k of harmonic k in eq. (3)"),
])
def harmonics(record, upstream, params):
    """Harmonic separation by inverse CWT, decay rates of each harmonic, eq. (4) terms."""
    from ..signal import eq4_terms, harmonic_decay, separate_harmonics

    sep = separate_harmonics(record.t, record.omega, n_harmonics=params.n_harmonics, wavelet=params.wavelet)
    dec = harmonic_decay(sep, smoothing=params.smoothing, end_level=params.end_level)
    env = upstream["envelope"].arrays["envelope"]
    comp = np.zeros((dec.component_envelopes.shape[0], env.values.size))
    m = min(env.values.size, dec.component_envelopes.shape[1])
    comp[:, :m] = dec.component_envelopes[:, :m]
    eq4 = eq4_terms(env.values, comp, env.dt, orders=dec.orders)
    metrics = {
        "reconstruction_error": float(sep.reconstruction_error),
        "mean_decay_rate": float(dec.mean_rate),
        "eq4_harmonic_term": float(eq4.harmonic_term),
        "eq4_interaction_term": float(eq4.interaction_term),
    }
    for k, order in enumerate(dec.orders):
        rate = dec.component_rates[k]
        if np.isfinite(dec.component_mean_rates[k]):
            metrics[f"mean_decay_rate_h{order}"] = float(dec.component_mean_rates[k])
        if np.any(np.isfinite(rate)):
            metrics[f"min_decay_rate_h{order}"] = float(np.nanmin(rate))
        metrics[f"alpha_h{order}"] = float(eq4.alphas[k])

    title = f"{record.meta.get('case', '')} θ0 = {record.meta.get('theta0_deg', 0):.3g}°"
    return AnalyzerResult(metrics=metrics, arrays={"separation": sep, "decay": dec, "eq4": eq4},
                          figures={"decay_rates": FigureRequest("tbexp.figures.analyzer_figures:decay_rate_figure",
                                                                (dec,), {"title": title})})
