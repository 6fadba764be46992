"""Fig. 3 style: the angular velocity with its envelope and the envelope maxima."""

from __future__ import annotations

import numpy as np

from .style import fast_figure


def velocity_envelope_figure(record, env, *, title: str | None = None, tmax: float | None = None):
    """θ'(t) with the envelope ⟨θ'⟩ and the maxima it interpolates (paper Fig. 3a, c, e).

    Parameters
    ----------
    record:
        The test's :class:`~tbexp.record.Record`.
    env:
        Its envelope (``tbexp.signal.envelope`` result).
    tmax:
        Right edge of the time axis (default: where the envelope ends, plus 10 %).
    """
    fig = fast_figure((8, 3.4), left=0.085, bottom=0.15, top=0.9)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(record.t, record.omega, color="0.15", lw=0.6, label="θ'")
    ax.plot(env.t, env.values, color="tab:blue", lw=1.6, label="envelope ⟨θ'⟩")
    ax.plot(env.peak_times, env.peak_values, "o", ms=3.5, color="tab:orange", label="maxima of |θ'|")
    for imp in [e for e in record.events if e.kind == "impact"]:
        ax.axvline(imp.time, color="tab:red", lw=0.4, alpha=0.35)
    nz = np.nonzero(np.asarray(env.values) > 0)[0]
    end = float(env.t[nz[-1]]) if nz.size else float(record.t[-1])
    ax.set_xlim(0, tmax or min(float(max(record.t[-1], env.t[-1])), 1.1 * end + 1.0))
    meta = record.meta
    ang = meta.get("theta0_nominal_deg", meta.get("theta0_deg"))
    ttl = title or f"{meta.get('case', '')}  θ0 = {ang:.3g}°" if ang is not None else (title or "")
    ax.set_title(ttl, fontsize=10)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angular velocity (rad/s)")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig
