"""The side-by-side table of ``tbexp paper`` (paper vs tbexp) and its text forms."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .numbers import FRICTION_LIMIT

__all__ = ["TABLE_COLS", "comparison_table", "repeat_claims", "nearest_row", "markdown", "csv_text", "claims_text", "jsonable"]


def repeat_claims(rows3: Sequence[Mapping[str, Any]], rows1: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The Case 3 claim on the repeats: mean of the repeats of each angle, Case 3 vs Case 1."""
    by1 = {float(r["theta0_deg"]): r for r in rows1}
    out = []
    for r3 in rows3:
        a = float(r3["theta0_deg"])
        r1 = by1.get(a, {})
        imp = float(r3.get("n_impacts_mean", math.nan))
        p3 = float(r3.get("tb_product_normalized_mean", math.nan))
        p1 = float(r1.get("tb_product_normalized_mean", math.nan))
        out.append({
            "theta0_deg": a, "n_impacts_mean": imp, "product_case3": p3,
            "product_case3_std": float(r3.get("tb_product_normalized_std", math.nan) or 0.0),
            "product_case1": p1, "product_case1_std": float(r1.get("tb_product_normalized_std", math.nan) or 0.0),
            "holds": bool((p3 > p1) if imp == 0 else (p3 < 0.6)),
        })
    return out


def nearest_row(rows: Sequence[Mapping[str, Any]], energy: float) -> Mapping[str, Any] | None:
    """The grid row whose mean input energy is nearest to ``energy`` (in log)."""
    good = [r for r in rows if "input_energy_mean" in r]
    return min(good, key=lambda r: abs(math.log(r["input_energy_mean"] / energy))) if good else None


def comparison_table(res: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The side-by-side table: quantity, paper, tbexp (noise-free), tbexp (repeats), energy, note."""
    c2, c3 = res["at_energy"]["case2"], res["at_energy"]["case3"]
    g2, g3 = res.get("grid_case2"), res.get("grid_case3")

    def ms(row, m, fmt):
        if not row or f"{m}_mean" not in row:
            return "–"
        return f"{format(row[f'{m}_mean'], fmt)} ± {format(row.get(f'{m}_std', 0.0) or 0.0, fmt)}"

    def grid_at(row):
        if not row:
            return ""
        return f" ({row['theta0_deg']:.1f}°, E = {row.get('input_energy_mean', math.nan):.3g})"

    def case_rows(n, c, g, storage_time, mean_decay_rate, product):
        """The storage time, decay rate and product rows of Case ``n``."""
        at = grid_at(g)
        return [
            {"quantity": f"Case {n} storage time Δt (s)", "paper": storage_time, "tbexp": f"{c.storage_time:.2f}",
             "repeats": ms(g, "storage_time", ".2f") + at, "energy": f"{c.energy:.3g} ({c.theta0_deg:.2f}°)"},
            {"quantity": f"Case {n} mean decay rate after Δt (1/s)", "paper": mean_decay_rate,
             "tbexp": f"{c.mean_decay_rate:.3f}", "repeats": "–", "energy": f"{c.energy:.3g}"},
            {"quantity": f"Case {n} normalised product", "paper": product, "tbexp": f"{c.tb_product_normalized:.3f}",
             "repeats": ms(g, "tb_product_normalized", ".3f") + at, "energy": f"{c.energy:.3g}"},
        ]

    rows = [
        {"quantity": "Case 2 bandwidth Δω (rad/s)", "paper": "0.22", "tbexp": f"{c2.bandwidth:.3f}",
         "repeats": ms(g2, "bandwidth", ".3f") + grid_at(g2), "energy": f"{c2.energy:.3g} ({c2.theta0_deg:.2f}°)"},
        *case_rows(2, c2, g2, "2.4", "0.24", "< 1"),
        *case_rows(3, c3, g3, "15.6", "0.18", "> 1"),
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


def markdown(rows: Sequence[Mapping[str, Any]], cols: Sequence[tuple[str, str]]) -> str:
    """A Markdown table of ``rows`` with the columns ``(key, heading)``."""
    head = "| " + " | ".join(c[1] for c in cols) + " |"
    sep = "|" + "|".join("---" for _ in cols) + "|"
    body = ["| " + " | ".join(str(r.get(c[0], "")) for c in cols) + " |" for r in rows]
    return "\n".join([head, sep, *body])


def csv_text(rows: Sequence[Mapping[str, Any]], cols: Sequence[tuple[str, str]]) -> str:
    """The rows as CSV text with the column keys as header."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[c[0] for c in cols])
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


TABLE_COLS = (("quantity", "quantity"), ("paper", "paper"), ("tbexp", "tbexp (noise-free model)"),
              ("repeats", "tbexp (mean ± std of repeats, nearest grid angle)"), ("energy", "energy (J kg⁻¹ m⁻²)"))


def jsonable(o):
    """``json.dumps`` default: dataclasses, numpy scalars and arrays, else ``str``."""
    from dataclasses import asdict, is_dataclass

    if is_dataclass(o) and not isinstance(o, type):
        return asdict(o)
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def claims_text(res: Mapping[str, Any]) -> str:
    """The Case 3 claim per grid angle (noise-free and repeats) as fixed-width text."""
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
