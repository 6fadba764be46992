"""``tbexp paper``: reproduce the paper's figures and numbers from scratch.

    tbexp paper [--out runs/paper] [--repeats 8] [--quick] [--case3 case3] [--workers 1] [--force]

Runs the three cases through the framework (``prepare``/``run_study``: eight simulated
repeats per paper angle with scatter and camera noise, plus the noise-free model curve),
Case 1 at the Case 3 angles (the "same angle" comparison), the harmonic analysis near
1e-2 J kg⁻¹ m⁻², the identification of a noisy 6° record validated on 15°, and the
restitution from a noisy Case 2 record. Writes ``<out>/figures/*.png``,
``<out>/results.md`` (the side-by-side table), ``results.json``, ``results.csv``, and one
MLflow run (experiment ``tbexp-paper``, store ``sqlite:///<out>/mlflow.db`` unless
``MLFLOW_TRACKING_URI`` is set) with every figure and the table; prints the table.

The science lives in pure functions (:func:`at_energy`, :func:`case3_claims`,
:func:`ambiguities`, …) that return numbers; :func:`main` does the I/O.

References
----------
Mojahed, Tsakmakidis, Bergman & Vakakis: Figs. 3, 4; Extended Data Figs. 1–4, 6; appendix
A1 (Case 2: Δω 0.22 rad/s, Δt 2.4 s, mean decay rate 0.24 1/s at ~1e-2; Case 3: Δt 15.6 s,
0.18 1/s), A4 (normalisation 1.75, R² 0.9967, r ≈ 0.6).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

__all__ = [
    "PAPER",
    "FRICTION_LIMIT",
    "compose_case",
    "run_cases",
    "noise_free",
    "at_energy",
    "harmonic_analysis",
    "case3_claims",
    "ambiguities",
    "identification",
    "restitution",
    "comparison_table",
    "reproduce",
    "main",
]

#: The numbers the paper quotes (SPEC section 5; appendix A1, A4).
PAPER = {
    "case2_bandwidth": 0.22,
    "case2_storage_time": 2.4,
    "case2_mean_decay_rate": 0.24,
    "case3_storage_time": 15.6,
    "case3_mean_decay_rate": 0.18,
    "normalization": 1.75,
    "r2": 0.9967,
    "restitution": 0.6,
    "critical_energy": 1e-2,
}

#: Δt·Δω of a linearly decaying envelope 1 − t/T: 4√(14/11)(1 − e^(−1/2)) (SPEC section 4).
FRICTION_LIMIT = 4.0 * math.sqrt(14.0 / 11.0) * (1.0 - math.exp(-0.5))

FIG3_ANGLES = {"case1": 15.0, "case2": 11.2, "case3": 9.6}  # the paper: ~15°, ~11°, ~9°
REFERENCE_ENERGY = 1e-2  # "~1e-2 J kg^-1 m^-2" (Ext. Data Figs. 1-4)


# --------------------------------------------------------------------------------------
# the framework's studies
# --------------------------------------------------------------------------------------
def compose_case(case: str, overrides: Sequence[str] = (), *, runs_dir: Path | None = None):
    """The composed, schema-validated Hydra config of one case (what ``tbexp case=…`` gets)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from .experiment.schema import register_schemas
    from .model.cases import conf_dir

    register_schemas()
    GlobalHydra.instance().clear()
    ov = [f"case={case}", *overrides]
    if runs_dir is not None:
        ov.append(f"runs_dir={Path(runs_dir).resolve()}")
    with initialize_config_dir(config_dir=str(conf_dir()), version_base=None):
        return compose(config_name="config", overrides=ov)


def run_cases(runs_dir: Path, *, repeats: int = 8, curve_points: int = 24, workers: int = 1, force: bool = False,
              case3: str = "case3", extra: Sequence[str] = ()) -> dict[str, Any]:
    """``run_study`` for Cases 1, 2, 3 and for Case 1 at the Case 3 angles.

    Returns ``{"case1": StudyOutcome, "case2": …, "case3": …, "case1_at_case3": …}``.
    """
    from .experiment.runner import run_study
    from .model.cases import load_case

    common = [f"repeats={repeats}", "progress=false", "tracking=none", f"workers={workers}",
              f"force={str(bool(force)).lower()}", "figures.per_angle=false", *extra]
    out = {}
    for key, case, ov in (
        ("case1", "case1", [f"figures.curve_points={curve_points}"]),
        ("case2", "case2", [f"figures.curve_points={curve_points}"]),
        ("case3", case3, [f"figures.curve_points={curve_points}"]),
    ):
        out[key] = run_study(compose_case(case, common + ov, runs_dir=runs_dir))
    angles = ",".join(str(a) for a in load_case(case3)["angles_deg"])
    out["case1_at_case3"] = run_study(compose_case("case1", common + [f"case.angles_deg=[{angles}]",
                                                                       "figures.curve_points=0"], runs_dir=runs_dir))
    return out


# --------------------------------------------------------------------------------------
# pure science on records and models
# --------------------------------------------------------------------------------------
def noise_free(model, theta0_deg: float, *, envelope: Mapping[str, Any] | None = None):
    """The noise-free record (until rest + 5 s, at most 300 s) and its T-B metrics."""
    import tbexp

    rec = tbexp.simulate(model, theta0_deg, duration=300.0, settle=5.0)
    params = {"envelope": dict(envelope)} if envelope else None
    return rec, tbexp.analyze(rec, params=params)


def wavelet_and_ridge(record):
    """Normalised CWT (cmor1.5-1.0, 0.05–20 Hz) of θ' and its fundamental ridge (Fig. 3)."""
    from .signal import fundamental_ridge, wavelet_spectrum

    fmax = min(20.0, 0.45 / record.dt)
    spec = wavelet_spectrum(record.t, record.omega, wavelet="cmor1.5-1.0", fmin=0.05, fmax=fmax)
    return spec, fundamental_ridge(spec)


def harmonic_analysis(record):
    """Harmonic separation (two harmonics, cmor8-1.0) and decay rates (appendix A1)."""
    from .signal import harmonic_decay, separate_harmonics

    sep = separate_harmonics(record.t, record.omega, n_harmonics=2, wavelet="cmor8-1.0")
    return sep, harmonic_decay(sep, smoothing=1.0, end_level=1e-2)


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
    from .model.landscape import release_angle_for_energy
    from .signal import mean_decay_rate, storage_time

    th = math.degrees(release_angle_for_energy(model, energy))
    rec, m = noise_free(model, th)
    sep, dec = harmonic_analysis(rec)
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


def case3_claims(model3, model1, angles_deg: Sequence[float]) -> list[Case3Claim]:
    """The paper's Case 3 claim at each grid angle, from the noise-free model (issue 8)."""
    out = []
    for a in angles_deg:
        rec3 = None
        try:
            rec3, m3 = noise_free(model3, a)
            p3, n3, e3 = float(m3["tb_product_normalized"]), int(m3["n_impacts"]), float(m3["input_energy"])
        except Exception:
            p3, n3, e3 = math.nan, -1, float(model3.input_energy(math.radians(a)))
        _, m1 = noise_free(model1, a)
        captured = False
        if rec3 is None:
            import tbexp

            rec3 = tbexp.simulate(model3, a, duration=300.0, settle=5.0)
        rest = [e for e in rec3.events if e.kind == "stick"]
        if rest and model3.barrier is not None:
            from .model.landscape import hill_top

            top = hill_top(model3)
            captured = rest[0].theta <= (top if top is not None else model3.barrier.angle) + 1e-12 or \
                rest[0].theta * model3.barrier.side > 0
        out.append(Case3Claim(a, e3, n3, p3, float(m1["tb_product_normalized"]), bool(captured)))
    return out


def ambiguities(models: Mapping[str, Any], energy: float = REFERENCE_ENERGY) -> dict[str, Any]:
    """What the paper leaves open, computed both ways.

    - the left edge of the envelope (spline, the paper's words; hold; linear): the
      normalised product of each case at ``energy``;
    - the input energy of Case 3: above the shifted equilibrium (tbexp) vs above the
      vertical V(θ0) − V(0) vs gravity only ½ω0²θ0², at the Case 3 grid angles.
    """
    from .model.landscape import release_angle_for_energy

    left = {}
    for case, m in models.items():
        th = math.degrees(release_angle_for_energy(m, energy))
        left[case] = {rule: float(noise_free(m, th, envelope={"left": rule})[1]["tb_product_normalized"])
                      for rule in ("spline", "hold", "linear")}
    m3 = models["case3"]
    from .model.cases import load_case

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


def identification(*, noise_deg: float = 0.005, seed: int = 6):
    """Identify eq. (5) on a noisy simulated 6° Case 1 record, validate on 15° (Ext. Data Fig. 6)."""
    import tbexp

    from .identify import identify, validate
    from .signal import velocity_acceleration

    def noisy(angle, s):
        rec = tbexp.simulate("case1", angle, duration=120.0)
        rng = np.random.default_rng(s)
        th = rec.theta + rng.normal(0.0, math.radians(noise_deg), rec.theta.shape)
        om, al = velocity_acceleration(rec.t, th)
        return rec.replace(theta=th, omega=om, alpha=al, events=(), energies=None,
                           meta={"source": "simulated+noise", "noise_deg": noise_deg})

    ident = identify(noisy(6.0, seed))
    val = validate(ident, noisy(15.0, seed + 1))
    return ident, val


def restitution(*, noise_deg: float = 0.005, seed: int = 11, theta0_deg: float = 11.2):
    """r from the impacts of a noisy simulated Case 2 record (eq. 6; the model's r is 0.6)."""
    import tbexp

    from .identify import restitution_from_impacts

    rec = tbexp.simulate("case2", theta0_deg, duration=60.0)
    rng = np.random.default_rng(seed)
    th = rec.theta + rng.normal(0.0, math.radians(noise_deg), rec.theta.shape)
    rec = rec.replace(theta=th, events=(), energies=None, meta={"source": "simulated+noise"})
    return restitution_from_impacts(rec)


def _row_at(rows: Sequence[Mapping[str, Any]], angle: float) -> Mapping[str, Any] | None:
    for r in rows:
        if abs(float(r["theta0_deg"]) - angle) < 1e-9:
            return r
    return None


def comparison_table(res: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The side-by-side table: quantity, paper, tbexp (noise-free), tbexp (repeats), energy, note."""
    c2, c3 = res["at_energy"]["case2"], res["at_energy"]["case3"]
    g2, g3 = res.get("grid_case2"), res.get("grid_case3")

    def ms(row, m, fmt):
        if not row or f"{m}_mean" not in row:
            return "–"
        return f"{format(row[f'{m}_mean'], fmt)} ± {format(row.get(f'{m}_std', 0.0) or 0.0, fmt)}"

    g2a = g2["theta0_deg"] if g2 else math.nan
    g3a = g3["theta0_deg"] if g3 else math.nan
    g2e = f" ({g2a:.1f}°, E = {g2.get('input_energy_mean', math.nan):.3g})" if g2 else ""
    g3e = f" ({g3a:.1f}°, E = {g3.get('input_energy_mean', math.nan):.3g})" if g3 else ""
    rows = [
        {"quantity": "Case 2 bandwidth Δω (rad/s)", "paper": "0.22", "tbexp": f"{c2.bandwidth:.3f}",
         "repeats": ms(g2, "bandwidth", ".3f") + g2e, "energy": f"{c2.energy:.3g} ({c2.theta0_deg:.2f}°)"},
        {"quantity": "Case 2 storage time Δt (s)", "paper": "2.4", "tbexp": f"{c2.storage_time:.2f}",
         "repeats": ms(g2, "storage_time", ".2f") + g2e, "energy": f"{c2.energy:.3g} ({c2.theta0_deg:.2f}°)"},
        {"quantity": "Case 2 mean decay rate after Δt (1/s)", "paper": "0.24", "tbexp": f"{c2.mean_decay_rate:.3f}",
         "repeats": "–", "energy": f"{c2.energy:.3g}"},
        {"quantity": "Case 2 normalised product", "paper": "< 1", "tbexp": f"{c2.tb_product_normalized:.3f}",
         "repeats": ms(g2, "tb_product_normalized", ".3f") + g2e, "energy": f"{c2.energy:.3g}"},
        {"quantity": "Case 3 storage time Δt (s)", "paper": "15.6", "tbexp": f"{c3.storage_time:.2f}",
         "repeats": ms(g3, "storage_time", ".2f") + g3e, "energy": f"{c3.energy:.3g} ({c3.theta0_deg:.2f}°)"},
        {"quantity": "Case 3 mean decay rate after Δt (1/s)", "paper": "0.18", "tbexp": f"{c3.mean_decay_rate:.3f}",
         "repeats": "–", "energy": f"{c3.energy:.3g}"},
        {"quantity": "Case 3 normalised product", "paper": "> 1", "tbexp": f"{c3.tb_product_normalized:.3f}",
         "repeats": ms(g3, "tb_product_normalized", ".3f") + g3e, "energy": f"{c3.energy:.3g}"},
        {"quantity": "Case 3 2nd harmonic: most negative decay rate (1/s)", "paper": "< 0 early",
         "tbexp": f"{c3.second_harmonic_min_rate:.3f}", "repeats": "–", "energy": f"{c3.energy:.3g}"},
        {"quantity": "normalisation of Δt·Δω", "paper": "1.75",
         "tbexp": f"{FRICTION_LIMIT:.4f} (friction limit); Case 1 raw {res['case1_low_raw']:.4f}",
         "repeats": "–", "energy": f"{res['case1_low_energy']:.3g} (Case 1 raw)"},
        {"quantity": "identification R² (6° → 15°)", "paper": "0.9967", "tbexp": f"{res['r2']:.4f}",
         "repeats": "–", "energy": "–"},
        {"quantity": "restitution r", "paper": "≈ 0.6",
         "tbexp": f"{res['restitution']:.3f} ± {res['restitution_std']:.3f}", "repeats": "–", "energy": "11.2° record"},
        {"quantity": "impact onset (critical) energy", "paper": "~1e-2",
         "tbexp": f"{res['onset_energy']:.4g} ({res['onset_deg']:.3f}°)", "repeats": "–", "energy": "–"},
    ]
    return rows


def _markdown(rows: Sequence[Mapping[str, Any]], cols: Sequence[tuple[str, str]]) -> str:
    head = "| " + " | ".join(c[1] for c in cols) + " |"
    sep = "|" + "|".join("---" for _ in cols) + "|"
    body = ["| " + " | ".join(str(r.get(c[0], "")) for c in cols) + " |" for r in rows]
    return "\n".join([head, sep, *body])


TABLE_COLS = (("quantity", "quantity"), ("paper", "paper"), ("tbexp", "tbexp (noise-free model)"),
              ("repeats", "tbexp (mean ± std of repeats, nearest grid angle)"), ("energy", "energy (J kg⁻¹ m⁻²)"))


# --------------------------------------------------------------------------------------
# the command
# --------------------------------------------------------------------------------------
def _save(fig, path: Path, dpi: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)


def reproduce(out: Path, *, repeats: int = 8, quick: bool = False, case3: str = "case3", workers: int = 1,
              force: bool = False, log=print) -> dict[str, Any]:
    """Run everything (studies cached under ``out/cache``); return the figures, the results and the studies."""
    from .experiment.results import results_table
    from .figures.paper import Fig3Panel, decay_rates_figure, fig3_figure, harmonic_separation_figure
    from .figures.tb import tb_energy_figure
    from .identify.figures import validation_figure
    from .model.cases import case_model, load_case
    from .model.landscape import impact_onset, landscape
    from .signal import envelope
    from .sources.base import TestSpec

    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    curve_points = 10 if quick else 24
    studies = run_cases(out, repeats=repeats, curve_points=curve_points, workers=workers, force=force, case3=case3)
    timings["studies"] = time.perf_counter() - t0
    log(f"tbexp paper: studies done in {timings['studies']:.1f} s")
    models = {"case1": case_model("case1"), "case2": case_model("case2"), "case3": case_model(case3)}
    figs: dict[str, Any] = {}

    # Fig. 4: all three cases on shared axes
    figs["fig4_tb_energy"] = tb_energy_figure(
        {k: {"rows": studies[k].rows, "curve": results_table(studies[k].curve),
             "curve_measured": results_table(studies[k].curve_measured)} for k in ("case1", "case2", "case3")},
        title=f"Fig. 4 — simulated: noise-free model (lines; dotted: as measured), {repeats} repeats per paper angle (mean ± std)",
    )
    # Fig. 3: one noisy repeat (the "experiment") per case
    panels = []
    for k in ("case1", "case2", "case3"):
        st = studies[k].study
        rec = st.source.load(TestSpec(case=st.case, theta0_deg=FIG3_ANGLES[k], repeat=0))
        env = envelope(rec.t, rec.omega)
        spec, ridge = wavelet_and_ridge(rec)
        panels.append(Fig3Panel(f"{k}: θ0 = {FIG3_ANGLES[k]:g}° (simulated test, repeat 0)", rec, env, spec, ridge))
    figs["fig3_velocity_wavelet"] = fig3_figure(panels)
    timings["fig3_fig4"] = time.perf_counter() - t0

    # Extended Data Figs. 1-4 near 1e-2
    at = {}
    for k, fig_sep, fig_dec, num in (("case2", "ext_fig1_case2_harmonics", "ext_fig2_case2_decay_rates", (1, 2)),
                                     ("case3", "ext_fig3_case3_harmonics", "ext_fig4_case3_decay_rates", (3, 4))):
        a, rec, sep, dec = at_energy(models[k], k)
        at[k] = a
        figs[fig_sep] = harmonic_separation_figure(
            sep, title=f"Extended Data Fig. {num[0]} — {k}, input energy {a.energy:.3g} J kg⁻¹ m⁻² "
                       f"(θ0 = {a.theta0_deg:.2f}°, noise-free model)")
        figs[fig_dec] = decay_rates_figure(
            dec, title=f"Extended Data Fig. {num[1]} — {k}: decay rates at {a.energy:.3g} J kg⁻¹ m⁻²")
    timings["ext_figs"] = time.perf_counter() - t0

    # Extended Data Fig. 6: identification on 6°, validation on 15°
    ident, val = identification()
    figs["ext_fig6_identification"] = validation_figure(
        val, title=f"Extended Data Fig. 6 — identified on a noisy 6° record, validated on 15°: R² = {val.r2:.4f}",
        measured_label="simulated test (model + 0.005° noise)")
    rest = restitution()

    # numbers
    land = landscape(models["case3"])
    onset = impact_onset(models["case3"])
    c1_low, m_low = noise_free(models["case1"], min(load_case("case1")["angles_deg"]))
    claims = case3_claims(models["case3"], models["case1"], load_case(case3)["angles_deg"])
    amb = ambiguities(models)
    timings["numbers"] = time.perf_counter() - t0

    # the repeats' claim check (mean of the repeats of each angle)
    rows3 = {float(r["theta0_deg"]): r for r in studies["case3"].rows}
    rows1 = {float(r["theta0_deg"]): r for r in studies["case1_at_case3"].rows}
    rep_claims = []
    for a, r3 in rows3.items():
        r1 = rows1.get(a, {})
        imp = float(r3.get("n_impacts_mean", math.nan))
        p3 = float(r3.get("tb_product_normalized_mean", math.nan))
        p1 = float(r1.get("tb_product_normalized_mean", math.nan))
        rep_claims.append({
            "theta0_deg": a, "n_impacts_mean": imp, "product_case3": p3,
            "product_case3_std": float(r3.get("tb_product_normalized_std", math.nan) or 0.0),
            "product_case1": p1, "product_case1_std": float(r1.get("tb_product_normalized_std", math.nan) or 0.0),
            "holds": bool((p3 > p1) if imp == 0 else (p3 < 0.6)),
        })

    def nearest(rows, e):
        good = [r for r in rows if "input_energy_mean" in r]
        return min(good, key=lambda r: abs(math.log(r["input_energy_mean"] / e))) if good else None

    res: dict[str, Any] = {
        "repeats": repeats, "quick": quick, "case3_config": case3,
        "at_energy": at,
        "grid_case2": nearest(studies["case2"].rows, REFERENCE_ENERGY),
        "grid_case3": nearest(studies["case3"].rows, REFERENCE_ENERGY),
        "case1_low_raw": float(m_low["tb_product"]), "case1_low_energy": float(m_low["input_energy"]),
        "r2": float(val.r2), "identified": {"omega0": ident.omega0, "viscous": ident.viscous, "friction": ident.friction},
        "restitution": float(rest.mean), "restitution_std": float(rest.std),
        "onset_energy": float(onset.energy), "onset_deg": float(onset.theta0_deg),
        "landscape": land.describe(),
        "claims": claims, "claims_repeats": rep_claims, "ambiguities": amb,
        "rows": {k: v.rows for k, v in studies.items()},
        "failed": {k: len(v.failed) for k, v in studies.items()},
    }
    res["table"] = comparison_table(res)
    res["timings"] = timings
    return {"figures": figs, "results": res, "studies": studies}


def _jsonable(o):
    from dataclasses import asdict, is_dataclass

    if is_dataclass(o):
        return asdict(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def claims_text(res: Mapping[str, Any]) -> str:
    lines = ["Case 3 claim at the grid angles (noise-free model; Case 1 simulated at the same angle):",
             f"{'θ0 (°)':>7} {'E_in':>9} {'impacts':>7} {'Case 3':>8} {'Case 1':>8} {'captured':>8} {'holds':>6}"]
    for c in res["claims"]:
        lines.append(f"{c.theta0_deg:7.2f} {c.energy:9.3e} {c.impacts:7d} {c.product_case3:8.4f} "
                     f"{c.product_case1:8.4f} {str(c.captured):>8} {str(c.holds):>6}")
    lines.append(f"Repeats (mean ± std of {res['repeats']}):")
    for c in res["claims_repeats"]:
        lines.append(f"{c['theta0_deg']:7.2f} impacts {c['n_impacts_mean']:.1f}  Case 3 {c['product_case3']:.4f} ± "
                     f"{c['product_case3_std']:.4f}  Case 1 {c['product_case1']:.4f} ± {c['product_case1_std']:.4f}  "
                     f"holds {c['holds']}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``tbexp paper``: see the module docstring."""
    p = argparse.ArgumentParser(prog="tbexp paper", description="reproduce the paper's figures and numbers")
    p.add_argument("--out", default="runs/paper", help="output folder (default runs/paper)")
    p.add_argument("--repeats", type=int, default=None, help="repeats per angle (default 8; --quick: 2)")
    p.add_argument("--quick", action="store_true", help="2 repeats, 10-point model curves")
    p.add_argument("--case3", default="case3", help="Case 3 config (case3, case3_hill_in_front, …)")
    p.add_argument("--workers", type=int, default=1, help="processes for the tests of each case")
    p.add_argument("--force", action="store_true", help="recompute cached tests")
    p.add_argument("--dpi", type=int, default=100)
    p.add_argument("--no-mlflow", action="store_true", help="do not log an MLflow run")
    a = p.parse_args(list(argv) if argv is not None else None)
    repeats = a.repeats if a.repeats is not None else (2 if a.quick else 8)
    if repeats < 1:
        p.error("--repeats must be at least 1")
    out = Path(a.out).expanduser().resolve()
    t0 = time.perf_counter()
    done = reproduce(out, repeats=repeats, quick=a.quick, case3=a.case3, workers=a.workers, force=a.force,
                     log=lambda s: print(s, file=sys.stderr))
    figs, res = done["figures"], done["results"]
    figdir = out / "figures"
    for name, fig in figs.items():
        _save(fig, figdir / f"{name}.png", a.dpi)
    table_md = _markdown(res["table"], TABLE_COLS)
    text = "\n\n".join([f"# tbexp paper ({repeats} repeats{', quick' if a.quick else ''}, Case 3: {a.case3})",
                        table_md, "```\n" + claims_text(res) + "\n```"])
    (out / "results.md").write_text(text + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[c[0] for c in TABLE_COLS])
    w.writeheader()
    w.writerows(res["table"])
    (out / "results.csv").write_text(buf.getvalue())
    (out / "results.json").write_text(json.dumps({k: v for k, v in res.items()}, default=_jsonable, indent=1))
    res["timings"]["total"] = time.perf_counter() - t0
    if not a.no_mlflow:
        from .tracking.mlflow_tracker import Tracker, git_commit, resolve_tracking_uri

        tr = Tracker(resolve_tracking_uri(None, out), "tbexp-paper", out)
        rid = tr.start_run("paper", tags={"tbexp.kind": "paper", "repeats": repeats, "quick": a.quick,
                                          "case3": a.case3, "git_commit": git_commit()})
        metrics = {
            "case2_bandwidth": res["at_energy"]["case2"].bandwidth,
            "case2_storage_time": res["at_energy"]["case2"].storage_time,
            "case2_mean_decay_rate": res["at_energy"]["case2"].mean_decay_rate,
            "case3_storage_time": res["at_energy"]["case3"].storage_time,
            "case3_mean_decay_rate": res["at_energy"]["case3"].mean_decay_rate,
            "case3_product_at_1e-2": res["at_energy"]["case3"].tb_product_normalized,
            "r2": res["r2"], "restitution": res["restitution"], "friction_limit": FRICTION_LIMIT,
            "case3_onset_energy": res["onset_energy"],
            "case3_claims_hold": float(all(c.holds for c in res["claims"])),
            "wall_time": res["timings"]["total"],
        }
        tr.log(rid, metrics=metrics, params={"repeats": repeats, "quick": a.quick, "case3": a.case3})
        for name, fig in figs.items():
            tr.log_figure(rid, fig, f"{name}.png", dpi=a.dpi)
        tr.log_text(rid, text, "results.md")
        tr.log_text(rid, buf.getvalue(), "results.csv")
        tr.finish(rid)
        print(f"MLflow run {rid} in {tr.uri} (experiment tbexp-paper)", file=sys.stderr)
    print(text)
    print(f"\nfigures: {figdir}   wall time {res['timings']['total']:.1f} s")
    return 0
