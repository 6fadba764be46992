"""Fig. 4 style: bandwidth, storage time and normalised T-B product against input energy."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..signal.product import PAPER_NORMALIZATION
from .style import CURVE_COLOR, case_style

PANELS = (
    ("bandwidth", "bandwidth Δω (rad/s)", "(a)"),
    ("storage_time", "storage time Δt (s)", "(b)"),
    ("tb_product_normalized", "Δt·Δω / 1.75", "(c)"),
)


def tb_energy_figure(
    cases: Mapping[str, Mapping[str, Sequence[Mapping[str, Any]]]],
    *,
    title: str | None = None,
    normalization: float = PAPER_NORMALIZATION,
):
    """Three panels against input energy (log axis): mean ± std error bars per angle and the
    dense noise-free simulated curve, with the unity line on the product panel (paper Fig. 4).

    Parameters
    ----------
    cases:
        ``{case: {"rows": per-angle statistics (``<metric>_mean``, ``<metric>_std``),
        "curve": per-test rows of the noise-free curve (metrics by name), optionally
        "curve_measured": the same model through the measurement chain (dotted)}}``.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.8))
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    for i, (case, data) in enumerate(cases.items()):
        st = case_style(case, i)
        curve = sorted(
            [r for r in data.get("curve", []) if _num(r.get("input_energy"))], key=lambda r: float(r["input_energy"])
        )
        measured = sorted(
            [r for r in data.get("curve_measured", []) if _num(r.get("input_energy"))],
            key=lambda r: float(r["input_energy"]),
        )
        rows = [r for r in data.get("rows", []) if _num(r.get("input_energy_mean"))]
        for ax, (m, label, tag) in zip(axes, PANELS, strict=False):
            label = label.replace("1.75", f"{normalization:g}")
            if curve:
                x = np.array([float(r["input_energy"]) for r in curve if _num(r.get(m))])
                y = np.array([float(r[m]) for r in curve if _num(r.get(m))])
                ax.plot(x, y, ls=st["ls"], color=CURVE_COLOR.get(case, st["color"]), lw=1.3,
                        label=f"{st['label']}: model")
            if measured:  # the model through the measurement chain (θ' differentiated and filtered)
                x = np.array([float(r["input_energy"]) for r in measured if _num(r.get(m))])
                y = np.array([float(r[m]) for r in measured if _num(r.get(m))])
                ax.plot(x, y, ls=(0, (1, 1.5)), color=CURVE_COLOR.get(case, st["color"]), lw=1.6, alpha=0.8,
                        label=f"{st['label']}: model as measured")
            pts = [r for r in rows if _num(r.get(f"{m}_mean"))]
            if pts:
                ax.errorbar(
                    [float(r["input_energy_mean"]) for r in pts],
                    [float(r[f"{m}_mean"]) for r in pts],
                    yerr=[float(r.get(f"{m}_std", 0.0) or 0.0) for r in pts],
                    xerr=[float(r.get("input_energy_std", 0.0) or 0.0) for r in pts],
                    fmt="o", ms=4, capsize=3, color=st["color"], mfc="white", label=f"{st['label']}: tests (mean ± std)",
                )
            ax.set_xscale("log")
            ax.set_xlabel("input energy (J kg⁻¹ m⁻²)")
            ax.set_ylabel(label)
            ax.set_title(tag, loc="left", fontsize=10)
            ax.grid(alpha=0.3, which="both")
    axes[2].axhline(1.0, color="0.4", lw=0.8, ls=":", label="classical limit")
    # one legend below the panels: inside panel (c) it covers the data
    handles, labels = axes[2].get_legend_handles_labels()
    ncol = min(4, max(1, len(labels)))
    _fixed_layout(fig, legend_rows=-(-len(labels) // ncol), title=bool(title))
    fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.02 / fig.get_figheight()), ncol=ncol,
               fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11, y=1 - 0.08 / fig.get_figheight(), va="top")
    return fig


def _fixed_layout(fig, *, legend_rows: int, title: bool) -> None:
    """Margins in inches for the panels, their labels, the legend rows below and the title.

    A layout engine measures every text twice and took about 40 % of drawing this figure;
    the three panels' decorations are the same every time, so fixed margins do.
    """
    panels_in, legend_in = 3.3, 0.1 + 0.19 * legend_rows
    bottom_in = 0.56 + legend_in  # tick labels and the x label, then the legend
    top_in = 0.5 if title else 0.3  # the panel tags (a)-(c), and the title above them
    height = panels_in + bottom_in + top_in
    fig.set_size_inches(13, height)
    fig.subplots_adjust(left=0.055, right=0.99, bottom=bottom_in / height, top=1 - top_in / height, wspace=0.22)


def _num(v: Any) -> bool:
    try:
        return np.isfinite(float(v))
    except (TypeError, ValueError):
        return False
