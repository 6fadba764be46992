"""The T-B landscape of a design study: normalised product over input energy × a parameter."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.colors import TwoSlopeNorm

from .style import new_figure


def tb_landscape_figure(points: Sequence[Mapping[str, Any]], parameter: str, *, fixed: Mapping[str, Any] | None = None,
                        metric: str = "tb_product_normalized_mean"):
    """One marker per (input energy, parameter value), coloured by the normalised product.

    The colour scale is diverging about 1 (the classical limit): red above, blue below.

    Parameters
    ----------
    points:
        Per-angle rows with ``input_energy_mean``, ``metric`` and the parameter's value.
    parameter:
        The swept parameter's key (e.g. ``case.magnets.strength``).
    fixed:
        The other swept parameters and the values they are held at (shown in the title).
    """
    x = np.array([_num(p.get("input_energy_mean")) for p in points])
    y = np.array([_num(p.get(parameter)) for p in points])
    z = np.array([_num(p.get(metric)) for p in points])
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & (x > 0)
    x, y, z = x[ok], y[ok], z[ok]
    fig = new_figure(figsize=(7.5, 4.6))
    ax = fig.add_subplot(1, 1, 1)
    lo, hi = (min(z.min(), 0.99), max(z.max(), 1.01)) if z.size else (0.5, 1.5)
    norm = TwoSlopeNorm(vcenter=1.0, vmin=lo, vmax=hi)
    sc = ax.scatter(x, y, c=z, cmap="RdBu_r", norm=norm, s=90, marker="s", edgecolors="0.3", linewidths=0.4)
    levels = np.unique(y)
    ax.set_xscale("log")
    ax.set_xlabel("input energy (J kg⁻¹ m⁻²)")
    ax.set_ylabel(parameter)
    if levels.size:
        ax.set_yticks(levels)
    cb = fig.colorbar(sc, ax=ax, label="Δt·Δω / 1.75 (1 = classical limit)")
    cb.set_ticks(np.unique(np.round(np.concatenate([np.linspace(lo, 1.0, 4), np.linspace(1.0, hi, 4)]), 2)))
    title = f"T-B landscape over {parameter}"
    if fixed:
        title += "\n(" + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in fixed.items()) + ")"
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    return fig


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")
