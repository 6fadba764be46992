"""``tbexp paper``: run the studies, make the figures, write the table, log one MLflow run.

    tbexp paper [--runs-dir runs] [--out runs/paper] [--repeats 8] [--quick] [--case3 case3] [--workers 1] [--force]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...experiment.config.schema import FiguresConfig, TbexpConfig
from ...paper.numbers import (
    FIG3_ANGLES,
    FRICTION_LIMIT,
    REFERENCE_ENERGY,
    ambiguities,
    at_energy,
    case3_claims,
    identification,
    restitution,
    wavelet_and_ridge,
)
from ...paper.studies import noise_free, run_cases
from ...paper.table import (
    TABLE_COLS,
    claims_text,
    comparison_table,
    csv_text,
    jsonable,
    markdown,
    nearest_row,
    repeat_claims,
)

__all__ = ["reproduce", "main"]


def _figures(studies, models, repeats: int) -> dict[str, Any]:
    """Figs. 3 and 4 from the studies (one noisy repeat per case for Fig. 3)."""
    from ...experiment.cache.results import results_table
    from ...figures.tb import tb_energy_figure
    from ...figures.wavelet import Fig3Panel, fig3_figure
    from ...signal import envelope
    from ...sources.base import TestSpec

    figs: dict[str, Any] = {}
    figs["fig4_tb_energy"] = tb_energy_figure(
        {k: {"rows": studies[k].rows, "curve": results_table(studies[k].curve),
             "curve_measured": results_table(studies[k].curve_measured)} for k in ("case1", "case2", "case3")},
        title=f"Fig. 4 — simulated: noise-free model (lines; dotted: as measured), {repeats} repeats per paper angle (mean ± std)",
    )
    panels = []
    for k in ("case1", "case2", "case3"):
        st = studies[k].study
        rec = st.source.load(TestSpec(case=st.case, theta0_deg=FIG3_ANGLES[k], repeat=0))
        spec, ridge = wavelet_and_ridge(rec)
        panels.append(Fig3Panel(f"{k}: θ0 = {FIG3_ANGLES[k]:g}° (simulated test, repeat 0)", rec,
                                envelope(rec.t, rec.omega), spec, ridge))
    figs["fig3_velocity_wavelet"] = fig3_figure(panels)
    return figs


def _harmonic_figures(models) -> tuple[dict[str, Any], dict[str, Any]]:
    """Extended Data Figs. 1-4 near 1e-2 and the numbers behind them."""
    from ...figures.wavelet import decay_rates_figure, harmonic_separation_figure

    figs: dict[str, Any] = {}
    at = {}
    for k, fig_sep, fig_dec, num in (("case2", "ext_fig1_case2_harmonics", "ext_fig2_case2_decay_rates", (1, 2)),
                                     ("case3", "ext_fig3_case3_harmonics", "ext_fig4_case3_decay_rates", (3, 4))):
        a, _, sep, dec = at_energy(models[k], k)
        at[k] = a
        figs[fig_sep] = harmonic_separation_figure(
            sep, title=f"Extended Data Fig. {num[0]} — {k}, input energy {a.energy:.3g} J kg⁻¹ m⁻² "
                       f"(θ0 = {a.theta0_deg:.2f}°, noise-free model)")
        figs[fig_dec] = decay_rates_figure(
            dec, title=f"Extended Data Fig. {num[1]} — {k}: decay rates at {a.energy:.3g} J kg⁻¹ m⁻²")
    return figs, at


def reproduce(out: Path, *, repeats: int = TbexpConfig.repeats, quick: bool = False, case3: str = "case3", workers: int = 1,
              force: bool = False, log=print) -> dict[str, Any]:
    """Run everything (studies cached under ``out/cache``); return the figures, the results and the studies."""
    from ...identify.figures import validation_figure
    from ...model.cases import case_model, load_case
    from ...model.landscape import impact_onset, landscape

    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    studies = run_cases(out, repeats=repeats, curve_points=10 if quick else FiguresConfig.curve_points, workers=workers, force=force,
                        case3=case3)
    timings["studies"] = time.perf_counter() - t0
    log(f"tbexp paper: studies done in {timings['studies']:.1f} s")
    models = {"case1": case_model("case1"), "case2": case_model("case2"), "case3": case_model(case3)}
    figs = _figures(studies, models, repeats)
    timings["fig3_fig4"] = time.perf_counter() - t0
    ext, at = _harmonic_figures(models)
    figs.update(ext)
    timings["ext_figs"] = time.perf_counter() - t0

    ident, val = identification()
    figs["ext_fig6_identification"] = validation_figure(
        val, title=f"Extended Data Fig. 6 — identified on a noisy 6° record, validated on 15°: R² = {val.r2:.4f}",
        measured_label="simulated test (model + 0.005° noise)")
    rest = restitution()
    onset = impact_onset(models["case3"])
    _, m_low = noise_free(models["case1"], min(load_case("case1")["angles_deg"]))
    timings["numbers"] = time.perf_counter() - t0

    res: dict[str, Any] = {
        "repeats": repeats, "quick": quick, "case3_config": case3,
        "at_energy": at,
        "grid_case2": nearest_row(studies["case2"].rows, REFERENCE_ENERGY),
        "grid_case3": nearest_row(studies["case3"].rows, REFERENCE_ENERGY),
        "case1_low_raw": float(m_low["tb_product"]), "case1_low_energy": float(m_low["input_energy"]),
        "r2": float(val.r2), "identified": {"omega0": ident.omega0, "viscous": ident.viscous, "friction": ident.friction},
        "restitution": float(rest.mean), "restitution_std": float(rest.std),
        "onset_energy": float(onset.energy), "onset_deg": float(onset.theta0_deg),
        "landscape": landscape(models["case3"]).describe(),
        "claims": case3_claims(models["case3"], models["case1"], load_case(case3)["angles_deg"]),
        "claims_repeats": repeat_claims(studies["case3"].rows, studies["case1_at_case3"].rows),
        "ambiguities": ambiguities(models),
        "rows": {k: v.rows for k, v in studies.items()},
        "failed": {k: len(v.failed) for k, v in studies.items()},
    }
    res["table"] = comparison_table(res)
    res["timings"] = timings
    return {"figures": figs, "results": res, "studies": studies}


PAPER_EXPERIMENT = "tbexp-paper-figures"  # beside the study's tbexp-paper, in the same store


def _log_mlflow(runs_dir: Path, figs, res, text: str, table_csv: str, *, repeats: int, quick: bool, case3: str,
                dpi: int) -> None:
    from ...tracking.mlflow_tracker import Tracker, git_commit, resolve_tracking_uri

    tr = Tracker(resolve_tracking_uri(None, runs_dir), PAPER_EXPERIMENT, runs_dir)
    rid = tr.start_run("paper", tags={"tbexp.kind": "paper", "repeats": repeats, "quick": quick,
                                      "case3": case3, "git_commit": git_commit()})
    at2, at3 = res["at_energy"]["case2"], res["at_energy"]["case3"]
    metrics = {
        "case2_bandwidth": at2.bandwidth,
        "case2_storage_time": at2.storage_time,
        "case2_mean_decay_rate": at2.mean_decay_rate,
        "case3_storage_time": at3.storage_time,
        "case3_mean_decay_rate": at3.mean_decay_rate,
        "case3_product_at_1e-2": at3.tb_product_normalized,
        "r2": res["r2"], "restitution": res["restitution"], "friction_limit": FRICTION_LIMIT,
        "case3_onset_energy": res["onset_energy"],
        "case3_claims_hold": float(all(c.holds for c in res["claims"])),
        "wall_time": res["timings"]["total"],
    }
    tr.log(rid, metrics=metrics,
           params={"repeats": repeats, "quick": quick, "case3": case3})
    for name, fig in figs.items():
        tr.log_figure(rid, fig, f"{name}.png", dpi=dpi)
    tr.log_text(rid, text, "results.md")
    tr.log_text(rid, table_csv, "results.csv")
    tr.finish(rid)
    print(f"MLflow run {rid} in {tr.uri} (experiment {PAPER_EXPERIMENT})", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """``tbexp paper``: see the package docstring."""
    p = argparse.ArgumentParser(prog="tbexp paper", description="reproduce the paper's figures and numbers")
    p.add_argument("--runs-dir", default="runs",
                   help="the runs folder whose MLflow store gets the run (default runs: runs/mlflow.db, as the study's)")
    p.add_argument("--out", default=None, help="output folder for the figures and tables (default <runs-dir>/paper)")
    p.add_argument("--repeats", type=int, default=None, help=f"repeats per angle (default {TbexpConfig.repeats}; --quick: 2)")
    p.add_argument("--quick", action="store_true", help="a reduced reproduction: 2 repeats, 10-point model curves")
    p.add_argument("--case3", default="case3", help="Case 3 config (case3, case3_hill_in_front, …)")
    p.add_argument("--workers", type=int, default=1, help="processes for the tests of each case")
    p.add_argument("--force", action="store_true", help="recompute cached tests")
    p.add_argument("--dpi", type=int, default=100)
    p.add_argument("--no-mlflow", action="store_true", help="do not log an MLflow run")
    a = p.parse_args(list(argv) if argv is not None else None)
    repeats = a.repeats if a.repeats is not None else (2 if a.quick else TbexpConfig.repeats)
    if repeats < 1:
        p.error("--repeats must be at least 1")
    runs_dir = Path(a.runs_dir).expanduser().resolve()
    out = Path(a.out).expanduser().resolve() if a.out else runs_dir / "paper"
    t0 = time.perf_counter()
    done = reproduce(out, repeats=repeats, quick=a.quick, case3=a.case3, workers=a.workers, force=a.force,
                     log=lambda s: print(s, file=sys.stderr))
    figs, res = done["figures"], done["results"]
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    for name, fig in figs.items():
        fig.savefig(figdir / f"{name}.png", dpi=a.dpi)
    text = "\n\n".join([f"# tbexp paper ({repeats} repeats{', quick' if a.quick else ''}, Case 3: {a.case3})",
                        markdown(res["table"], TABLE_COLS), "```\n" + claims_text(res) + "\n```"])
    (out / "results.md").write_text(text + "\n")
    table_csv = csv_text(res["table"], TABLE_COLS)
    (out / "results.csv").write_text(table_csv)
    (out / "results.json").write_text(json.dumps(res, default=jsonable, indent=1))
    res["timings"]["total"] = time.perf_counter() - t0
    if not a.no_mlflow:
        _log_mlflow(runs_dir, figs, res, text, table_csv, repeats=repeats, quick=a.quick, case3=a.case3, dpi=a.dpi)
    print(text)
    print(f"\nfigures: {figdir}   wall time {res['timings']['total']:.1f} s")
    return 0
