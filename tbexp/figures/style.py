"""Shared figure style: Agg backend, the paper's case colours."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)

CASE_STYLE = {
    "case1": {"color": "#2ca02c", "label": "Case 1 (no impacts)", "ls": "-."},
    "case2": {"color": "#d62728", "label": "Case 2 (impacts)", "ls": "-"},
    "case3": {"color": "#000000", "label": "Case 3 (impacts + magnets)", "ls": "--"},
}
CURVE_COLOR = {"case1": "#2ca02c", "case2": "#1f77b4", "case3": "#7f7f7f"}


def case_style(case: str, i: int = 0) -> dict:
    if case in CASE_STYLE:
        return CASE_STYLE[case]
    cyc = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]  # (not pyplot: 0.1 s of import)
    return {"color": cyc[i % len(cyc)], "label": case, "ls": "-"}


def new_figure(*args, **kwargs):
    """A Figure not registered with pyplot's global state (safe in threads and workers)."""
    from matplotlib.figure import Figure

    kwargs.setdefault("layout", "constrained")
    return Figure(*args, **kwargs)


def fast_figure(figsize, *, left: float = 0.09, right: float = 0.98, bottom: float = 0.14, top: float = 0.9,
                **kwargs):
    """A per-test figure with fixed margins: no layout engine.

    Constrained layout measures every text twice and costs about half of a ``savefig`` of
    a one-panel figure; per-test figures are drawn by the hundred, so they use fixed margins
    (in figure fractions) instead.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, **kwargs)
    fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top)
    return fig
