"""The built-in analyzers: the T-B chain of docs/physics.md §3.

They are registered in ``pyproject.toml`` under the ``tbexp.analyzers`` entry-point
group, exactly as a third-party plugin would be.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

from ..signal.product import PAPER_NORMALIZATION
from .base import AnalyzerError, AnalyzerResult, FigureRequest, Metric, analyzer

__all__ = ["envelope", "bandwidth", "storage_time", "tb_product", "input_energy", "impacts"]


@dataclass(frozen=True)
class EnvelopeParams:
    min_separation: float = 0.75  # s
    min_height: float = 0.01  # rad/s
    left: str = "spline"  # spline | hold | linear
    max_gap: float | None = 4.0  # × median spacing: later maxima are after the motion ended (None: keep all)
    # a measured record without a case: warn when more than this fraction of the envelope's
    # support lies past the record's end (None: never)
    extrapolated_warning: float | None = 0.1

    def __post_init__(self):
        if self.min_separation <= 0:
            raise ValueError(f"min_separation must be positive, got {self.min_separation}")
        if self.min_height < 0:
            raise ValueError(f"min_height must be non-negative, got {self.min_height}")
        if self.left not in ("spline", "hold", "linear"):
            raise ValueError(f"left must be 'spline', 'hold' or 'linear', got {self.left!r}")
        if self.extrapolated_warning is not None and not 0 <= self.extrapolated_warning < 1:
            raise ValueError(f"extrapolated_warning must be in [0, 1) or None, got {self.extrapolated_warning}")


def _warn_if_extrapolated(record, env, limit: float | None) -> None:
    """Warn when a measured record analysed without a case ends long before its envelope does.

    With a case, the source's sanity check already says that the record ends before the
    motion settled (and by how much that biases the bandwidth); without one, only the
    envelope knows that its end is an extrapolation.
    """
    if limit is None or record.model is not None or record.source == "simulated":
        return
    t0, t_rec = float(record.t[0]), float(record.t[-1])
    support = float(env.t_end) - t0
    past = float(env.t_end) - t_rec
    if support > 0 and past > limit * support:
        warnings.warn(f"envelope: the record ends at {t_rec - t0:.1f} s but its envelope reaches zero only at "
                      f"{support:.1f} s, by extrapolation ({100 * past / support:.0f} % of its support): "
                      "storage_time and bandwidth rest on that extrapolation; record until the pendulum is at rest",
                      stacklevel=2)


@analyzer(name="envelope", params=EnvelopeParams, version="1", metrics=[
    Metric("envelope_peaks", "1", "number of maxima of |θ'| the envelope goes through"),
    Metric("envelope_end", "s", "time of the last envelope maximum (end of the motion)"),
])
def envelope(record, upstream, params):
    """Envelope ⟨θ'⟩: maxima of |θ'| ≥ 0.75 s apart and ≥ 0.01 rad/s, Akima spline (appendix A3)."""
    from ..signal import envelope as envelope_fn

    try:
        env = envelope_fn(
            record.t,
            record.omega,
            min_separation=params.min_separation,
            min_height=params.min_height,
            left=params.left,
            max_gap=params.max_gap,
        )
    except ValueError as exc:
        raise AnalyzerError(str(exc)) from None
    _warn_if_extrapolated(record, env, params.extrapolated_warning)

    return AnalyzerResult(
        metrics={"envelope_peaks": float(len(env.peak_times)), "envelope_end": float(env.t_end)},
        arrays={"envelope": env},
        figures={"velocity_envelope": FigureRequest("tbexp.figures.velocity:velocity_envelope_figure", (record, env))},
    )


@analyzer(name="bandwidth", requires=("envelope",), version="1",
          metrics=[Metric("bandwidth", "rad/s", "RMS bandwidth Δω of the envelope, eq. (2)")])
def bandwidth(record, upstream, params):
    """RMS bandwidth Δω of the envelope, eq. (2) (rad/s)."""
    from ..signal import rms_bandwidth

    env = upstream["envelope"].arrays["envelope"]
    return AnalyzerResult(metrics={"bandwidth": float(rms_bandwidth(env.values, env.dt))})


@analyzer(name="storage_time", requires=("envelope",), version="1",
          metrics=[Metric("storage_time", "s", "storage time Δt: ⟨θ'⟩² falls to 1/e of its maximum")])
def storage_time(record, upstream, params):
    """Storage time Δt: the squared envelope first falls to 1/e of its maximum (s)."""
    from ..signal import storage_time as storage_time_fn

    env = upstream["envelope"].arrays["envelope"]
    return AnalyzerResult(metrics={"storage_time": float(storage_time_fn(env.t, env.values))})


@dataclass(frozen=True)
class ProductParams:
    normalization: float = PAPER_NORMALIZATION  # the paper's factor

    def __post_init__(self):
        if not self.normalization > 0:
            raise ValueError(f"normalization must be positive, got {self.normalization}")


@analyzer(name="tb_product", requires=("bandwidth", "storage_time"), params=ProductParams, version="1", metrics=[
    Metric("tb_product", "1", "time-bandwidth product Δt·Δω"),
    Metric("tb_product_normalized", "1", "Δt·Δω divided by the normalization (the paper: 1.75)"),
])
def tb_product(record, upstream, params):
    """Time-bandwidth product Δt·Δω, raw and divided by the paper's 1.75."""
    from ..signal import tb_product as tb_product_fn

    p = tb_product_fn(upstream["storage_time"].metrics["storage_time"], upstream["bandwidth"].metrics["bandwidth"],
                      normalization=params.normalization)
    return AnalyzerResult(metrics={"tb_product": p.raw, "tb_product_normalized": p.normalized})


@analyzer(name="input_energy", version="1",
          metrics=[Metric("input_energy", "J kg⁻¹ m⁻²", "potential energy at release above rest, per unit inertia")])
def input_energy(record, upstream, params):
    """Input energy per unit inertia (J kg⁻¹ m⁻²): the potential at release above rest."""
    if record.input_energy is not None and record.source == "simulated":
        return AnalyzerResult(metrics={"input_energy": float(record.input_energy)})
    model = record.model
    if model is None:
        # A measured record (a video, a CSV) analysed on its own: the T-B product needs no
        # potential, so the rest of the analysis goes on; the energy axis needs the case.
        warnings.warn("input_energy: the record carries no model of the apparatus, so it has no input energy; "
                      "run it with case=<case> (or give the record a model) for the energy",
                      stacklevel=2)
        return AnalyzerResult(metrics={}, info={"input_energy": "no model"})
    # released from rest: without a recorded release angle, the first measured one
    theta0 = record.theta0 if record.theta0 is not None else float(record.theta[0])
    return AnalyzerResult(metrics={"input_energy": float(model.input_energy(theta0))})


@analyzer(name="impacts", version="1", metrics=[
    Metric("n_impacts", "1", "number of barrier impacts"),
    Metric("last_impact_time", "s", "time of the last impact (0 without impacts)"),
])
def impacts(record, upstream, params):
    """Number of barrier impacts and the last impact time (simulated records: exact events)."""
    imps = [e for e in record.events if e.kind == "impact"]
    last = imps[-1].time if imps else 0.0
    return AnalyzerResult(metrics={"n_impacts": float(len(imps)), "last_impact_time": float(last)})
