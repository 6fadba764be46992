"""The paper's numbers from the noise-free model and from simulated tests (pure: records in, numbers out).

The wavelet and harmonic analyses are the registered ``wavelet`` and ``harmonics`` analyzers,
run through :class:`~tbexp.analyzers.pipeline.AnalysisPlan` with the paper's parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .studies import noise_free

__all__ = [
    "FRICTION_LIMIT",
    "REFERENCE_ENERGY",
    "FIG3_ANGLES",
    "WAVELET_PARAMS",
    "HARMONIC_PARAMS",
    "wavelet_and_ridge",
    "harmonic_analysis",
    "AtEnergy",
    "at_energy",
    "Case3Claim",
    "case3_claims",
    "ambiguities",
    "identification",
    "restitution",
]

#: Δt·Δω of a linearly decaying envelope 1 − t/T: 4√(14/11)(1 − e^(−1/2)) (docs/physics.md,
#: "The time-bandwidth product").
FRICTION_LIMIT = 4.0 * math.sqrt(14.0 / 11.0) * (1.0 - math.exp(-0.5))

FIG3_ANGLES = {"case1": 15.0, "case2": 11.2, "case3": 9.6}  # the paper: ~15°, ~11°, ~9°
REFERENCE_ENERGY = 1e-2  # "~1e-2 J kg^-1 m^-2" (Ext. Data Figs. 1-4)

#: Fig. 3: the normalised CWT of θ' (complex Morlet cmor1.5-1.0, 0.05–20 Hz).
WAVELET_PARAMS = {"wavelet": "cmor1.5-1.0", "fmin": 0.05, "fmax": 20.0}
#: Appendix A1: two harmonics separated with a high-Q Morlet, decay rates until 1e-2 of the peak.
HARMONIC_PARAMS = {"n_harmonics": 2, "wavelet": "cmor8-1.0", "smoothing": 1.0, "end_level": 1e-2}


def _run(record, name: str, params: Mapping[str, Any]):
    from ..analyzers.pipeline import AnalysisPlan

    plan = AnalysisPlan.build([name], {name: dict(params)})
    return plan.run(record, raise_errors=True).results[name]


def wavelet_and_ridge(record):
    """Normalised CWT of θ' and its fundamental ridge (Fig. 3): the ``wavelet`` analyzer's arrays."""
    res = _run(record, "wavelet", WAVELET_PARAMS)
    return res.arrays["spectrum"], res.arrays["ridge"]


def harmonic_analysis(record):
    """Harmonic separation and decay rates (appendix A1): the ``harmonics`` analyzer's arrays."""
    res = _run(record, "harmonics", HARMONIC_PARAMS)
    return res.arrays["separation"], res.arrays["decay"]


@dataclass(frozen=True)
class AtEnergy:
    """A case's noise-free T-B numbers at one input energy (the paper's "~1e-2")."""

    case: str
    energy: float
    theta0_deg: float
    bandwidth: float
    storage_time: float
    tb_product_normalized: float
    n_impacts: int
    mean_decay_rate: float
    harmonic_mean_decay_rates: tuple[float, ...]
    second_harmonic_own_mean_rate: float
    second_harmonic_min_rate: float
    second_harmonic_life: float
    fundamental_life: float


def _life(t, env, level: float = 1e-2) -> float:
    """Time (s) at which an envelope's energy ⟨·⟩² has fallen for good below level × max."""
    e2 = np.asarray(env) ** 2
    if not e2.size or e2.max() <= 0:
        return math.nan
    above = np.nonzero(e2 > level * e2.max())[0]
    return float(t[above[-1]]) if above.size else math.nan


def at_energy(model, case: str, energy: float = REFERENCE_ENERGY):
    """Release at the angle whose input energy is ``energy`` and analyse it (noise-free).

    Returns ``(AtEnergy, record, separation, decay)``. The 2nd harmonic's mean decay rate is
    given two ways: over the full signal's interval [Δt, t_end] (tbexp's, the paper's
    reading) and after its own storage time (``second_harmonic_own_mean_rate``).
    """
    from ..analyzers.pipeline import DEFAULT_ANALYZERS
    from ..model.landscape import release_angle_for_energy
    from ..signal import mean_decay_rate, storage_time

    th = math.degrees(release_angle_for_energy(model, energy))
    rec, done = noise_free(model, th, analyzers=[*DEFAULT_ANALYZERS, "harmonics"],
                           params={"harmonics": HARMONIC_PARAMS})
    m = done.metrics
    sep, dec = done.results["harmonics"].arrays["separation"], done.results["harmonics"].arrays["decay"]
    k2 = dec.orders.index(2)
    c2 = dec.component_envelopes[k2]
    try:
        st2 = storage_time(dec.t, c2)
        own = mean_decay_rate(dec.t, c2, st2)
    except ValueError:
        own = math.nan
    r2 = dec.component_rates[k2]
    res = AtEnergy(
        case=case, energy=float(m["input_energy"]), theta0_deg=th, bandwidth=float(m["bandwidth"]),
        storage_time=float(m["storage_time"]), tb_product_normalized=float(m["tb_product_normalized"]),
        n_impacts=int(m["n_impacts"]), mean_decay_rate=float(dec.mean_rate),
        harmonic_mean_decay_rates=tuple(float(x) for x in dec.component_mean_rates),
        second_harmonic_own_mean_rate=float(own),
        second_harmonic_min_rate=float(np.nanmin(r2)) if np.isfinite(r2).any() else math.nan,
        second_harmonic_life=_life(dec.t, c2), fundamental_life=_life(dec.t, dec.component_envelopes[0]),
    )
    return res, rec, sep, dec


@dataclass(frozen=True)
class Case3Claim:
    """Case 3 against Case 1 at one Case 3 grid angle (noise-free)."""

    theta0_deg: float
    energy: float
    impacts: int
    product_case3: float
    product_case1: float
    captured: bool

    @property
    def holds(self) -> bool:
        """Above Case 1 without impacts; below 0.6 with impacts; never captured at the barrier."""
        if self.captured or not math.isfinite(self.product_case3):
            return False
        return self.product_case3 > self.product_case1 if self.impacts == 0 else self.product_case3 < 0.6


def _captured(model3, record) -> bool:
    """Whether the pendulum came to rest between the magnets' hill and the block (or on it)."""
    rest = [e for e in record.events if e.kind == "stick"]
    if not rest or model3.barrier is None:
        return False
    from ..model.landscape import hill_top

    top = hill_top(model3)
    edge = top if top is not None else model3.barrier.angle
    return bool(rest[0].theta <= edge + 1e-12 or rest[0].theta * model3.barrier.side > 0)


def case3_claims(model3, model1, angles_deg: Sequence[float]) -> list[Case3Claim]:
    """The paper's Case 3 claim at each grid angle, from the noise-free model."""
    from ..model.simulate import simulate
    from .studies import simulated_defaults

    out = []
    for a in angles_deg:
        rec3 = None
        try:
            rec3, m3 = noise_free(model3, a)
            p3, n3, e3 = float(m3["tb_product_normalized"]), int(m3["n_impacts"]), float(m3["input_energy"])
        except Exception:  # an analysis that fails (e.g. captured at once) counts as "does not hold"
            p3, n3, e3 = math.nan, -1, float(model3.input_energy(math.radians(a)))
        _, m1 = noise_free(model1, a)
        if rec3 is None:
            rec3 = simulate(model3, a, **simulated_defaults())
        out.append(Case3Claim(a, e3, n3, p3, float(m1["tb_product_normalized"]), _captured(model3, rec3)))
    return out


def ambiguities(models: Mapping[str, Any], energy: float = REFERENCE_ENERGY) -> dict[str, Any]:
    """What the paper leaves open, computed both ways.

    - the left edge of the envelope (spline, the paper's words; hold; linear): the
      normalised product of each case at ``energy``;
    - the input energy of Case 3: above the shifted equilibrium (tbexp) vs above the
      vertical V(θ0) − V(0) vs gravity only ½ω0²θ0², at the Case 3 grid angles.
    """
    from ..model.cases import load_case
    from ..model.landscape import release_angle_for_energy

    left = {}
    for case, m in models.items():
        th = math.degrees(release_angle_for_energy(m, energy))
        left[case] = {rule: float(noise_free(m, th, envelope={"left": rule})[1]["tb_product_normalized"])
                      for rule in ("spline", "hold", "linear")}
    m3 = models["case3"]
    defs = []
    for a in load_case("case3")["angles_deg"]:
        th = math.radians(a)
        defs.append({
            "theta0_deg": a,
            "above_equilibrium": float(m3.input_energy(th)),
            "above_vertical": float(m3.potential(th) - m3.potential(0.0)),
            "gravity_only": float(0.5 * m3.omega0**2 * th**2),
        })
    return {"left_edge": left, "energy_definition": defs}


def identification(*, noise_deg: float = 0.005, seed: int = 6, duration: float = 120.0):
    """Identify eq. (5) on a noisy simulated 6° Case 1 record, validate on 15° (Ext. Data Fig. 6)."""
    from ..identify import goodness_of_fit, identify
    from ..identify.response import noisy_simulation

    ident = identify(noisy_simulation("case1", 6.0, duration=duration, noise_deg=noise_deg, seed=seed))
    val = goodness_of_fit(ident, noisy_simulation("case1", 15.0, duration=duration, noise_deg=noise_deg, seed=seed + 1))
    return ident, val


def restitution(*, noise_deg: float = 0.005, seed: int = 11, theta0_deg: float = 11.2, duration: float = 60.0):
    """r from the impacts of a noisy simulated Case 2 record (eq. 6; the model's r is 0.6)."""
    from ..identify import restitution_from_impacts
    from ..identify.response import noisy_simulation

    return restitution_from_impacts(noisy_simulation("case2", theta0_deg, duration=duration, noise_deg=noise_deg,
                                                     seed=seed, differentiate=False))
