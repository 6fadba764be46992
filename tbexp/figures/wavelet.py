"""The paper's wavelet figures (spectra, harmonics, decay rates) as functions returning matplotlib Figures (no I/O).

- :func:`fig3_figure` — Fig. 3: per case, θ' with its envelope and the normalised wavelet
  spectrum with the fundamental ridge (log frequency axis);
- Fig. 4 — :func:`tbexp.figures.tb.tb_energy_figure`;
- :func:`harmonic_separation_figure` — Extended Data Figs. 1 (Case 2) and 3 (Case 3);
- :func:`decay_rates_figure` — Extended Data Figs. 2 (Case 2) and 4 (Case 3);
- Extended Data Fig. 6 — :func:`tbexp.identify.figures.validation_figure`.

References
----------
Mojahed, Tsakmakidis, Bergman & Vakakis, Figs. 3 and 4, Extended Data Figs. 1–4 and 6.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .style import new_figure

__all__ = ["Fig3Panel", "fig3_figure", "harmonic_separation_figure", "decay_rates_figure", "wavelet_axes"]

_LETTERS = "abcdefghijkl"


@dataclass(frozen=True)
class Fig3Panel:
    """What one row of Fig. 3 shows: a record, its envelope, wavelet spectrum and ridge."""

    label: str
    record: Any
    envelope: Any
    spectrum: Any
    ridge: Any


def wavelet_axes(ax, spectrum, magnitude=None, *, ridge=None, fmax: float = 5.0, tmax: float | None = None,
                 ridge_label: str = "fundamental ridge"):
    """Draw a normalised CWT magnitude (0–1) on a log frequency axis, with the ridge over it."""
    mag = spectrum.magnitude if magnitude is None else magnitude
    f = spectrum.frequencies
    keep = f <= fmax
    step = max(1, int(len(spectrum.t) // 1500))  # a light raster: every step-th sample
    im = ax.pcolormesh(spectrum.t[::step], f[keep], mag[keep][:, ::step], shading="auto", cmap="jet",
                       vmin=0.0, vmax=1.0, rasterized=True)
    if ridge is not None:
        ok = np.isfinite(ridge.frequency)
        ax.plot(ridge.t[ok], ridge.frequency[ok], color="white", lw=1.0, ls="--", label=ridge_label)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.6)
    ax.set_yscale("log")
    ax.set_ylim(max(float(f[keep][0]), 0.1), fmax)
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    ticks = [x for x in (0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0) if ax.get_ylim()[0] <= x <= fmax]
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    if tmax is not None:
        ax.set_xlim(0, tmax)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("frequency (Hz)")
    return im


def _end_of_motion(env, record) -> float:
    nz = np.nonzero(np.asarray(env.values) > 0)[0]
    end = float(env.t[nz[-1]]) if nz.size else float(record.t[-1])
    return min(float(record.t[-1]), 1.05 * end + 1.0)


def fig3_figure(panels: Sequence[Fig3Panel], *, fmax: float = 5.0):
    """Paper Fig. 3: per case θ'(t) with ⟨θ'⟩ (left) and the normalised wavelet magnitude
    with the fundamental ridge (right, log frequency axis).

    Parameters
    ----------
    panels:
        One :class:`Fig3Panel` per case (rows).
    fmax:
        Upper frequency shown (Hz): the fundamental ~0.45–0.65 Hz and its first harmonics.

    References
    ----------
    Paper Fig. 3a–f.
    """
    n = len(panels)
    fig = new_figure(figsize=(12, 3.0 * n))
    gs = fig.add_gridspec(n, 2, width_ratios=[1.0, 1.15])
    for i, p in enumerate(panels):
        tmax = _end_of_motion(p.envelope, p.record)
        ax = fig.add_subplot(gs[i, 0])
        ax.plot(p.record.t, p.record.omega, color="0.1", lw=0.5, label="θ'")
        ax.plot(p.envelope.t, p.envelope.values, color="tab:blue", lw=1.6, label="envelope ⟨θ'⟩")
        ax.set_xlim(0, tmax)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("θ' (rad/s)")
        ax.set_title(f"({_LETTERS[2 * i]}) {p.label}", loc="left", fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
        ax2 = fig.add_subplot(gs[i, 1])
        im = wavelet_axes(ax2, p.spectrum, ridge=p.ridge, fmax=fmax, tmax=tmax)
        ax2.set_title(f"({_LETTERS[2 * i + 1]}) normalised wavelet magnitude", loc="left", fontsize=9)
        fig.colorbar(im, ax=ax2, pad=0.01, label="|W| / max")
    return fig


def harmonic_separation_figure(separation, *, title: str | None = None, fmax: float = 5.0,
                               tmax: float | None = None):
    """Extended Data Figs. 1 and 3: time series (left) and wavelet spectra (right) of the
    full θ', its fundamental θ'_1 and its 2nd harmonic θ'_2.

    The component spectra show the CWT cells each harmonic owns (normalised by the full
    spectrum's maximum), the cells the inverse transform of that harmonic uses.

    References
    ----------
    Paper Extended Data Figs. 1 (Case 2) and 3 (Case 3); appendix A1.
    """
    sep = separation
    rows = [("full response θ'", sep.signal, sep.spectrum.magnitude),
            ("fundamental θ'₁", sep.component(1), sep.component_magnitude(1)),
            ("2nd harmonic θ'₂", sep.component(2), sep.component_magnitude(2))]
    if tmax is None:
        amp = np.abs(sep.signal)
        live = np.nonzero(amp > 0.01 * amp.max())[0]
        tmax = float(sep.t[live[-1]]) * 1.05 + 1.0 if live.size else float(sep.t[-1])
        tmax = min(tmax, float(sep.t[-1]))
    fig = new_figure(figsize=(12, 8.2))
    gs = fig.add_gridspec(3, 2, width_ratios=[1.0, 1.15])
    ylim = 1.05 * float(np.max(np.abs(sep.signal)))
    for i, (name, x, mag) in enumerate(rows):
        ax = fig.add_subplot(gs[i, 0])
        ax.plot(sep.t, x, color=("0.1", "tab:red", "tab:blue")[i], lw=0.6)
        ax.set_xlim(0, tmax)
        ax.set_ylim(-ylim, ylim)
        ax.set_ylabel(f"{name.split()[-1]} (rad/s)")
        ax.set_xlabel("time (s)")
        ax.set_title(f"({_LETTERS[2 * i]}) {name}", loc="left", fontsize=9)
        ax.grid(alpha=0.3)
        ax2 = fig.add_subplot(gs[i, 1])
        im = wavelet_axes(ax2, sep.spectrum, mag, ridge=sep.ridge if i < 2 else None, fmax=fmax, tmax=tmax)
        if i == 2:
            f2 = 2.0 * sep.ridge.frequency
            ok = np.isfinite(f2)
            ax2.plot(sep.ridge.t[ok], f2[ok], color="white", lw=1.0, ls=":", label="2 × fundamental")
            ax2.legend(loc="upper right", fontsize=7, framealpha=0.6)
        ax2.set_title(f"({_LETTERS[2 * i + 1]}) wavelet spectrum, {name.split(' θ')[0]}", loc="left", fontsize=9)
        fig.colorbar(im, ax=ax2, pad=0.01, label="|W| / max (full)")
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def decay_rates_figure(decay, *, title: str | None = None, tmax: float | None = None,
                       ylim: tuple[float, float] | None = None):
    """Extended Data Figs. 2 and 4: instantaneous decay rates γ = −d/dt ln⟨θ'_i⟩² of the full
    signal (black), the fundamental (red) and the 2nd harmonic (blue), with the storage time
    Δt (vertical line) and the mean decay rate after it (horizontal segment over the
    averaging interval).

    Parameters
    ----------
    decay:
        A :class:`tbexp.signal.decay.HarmonicDecay`.

    References
    ----------
    Paper Extended Data Figs. 2 (Case 2: mean 0.24 1/s, Δt 2.4 s) and 4 (Case 3: 0.18 1/s,
    Δt 15.6 s); appendix A1.
    """
    d = decay
    fig = new_figure(figsize=(11, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(d.t, d.rate, color="black", lw=1.4, label="full signal")
    colors = {1: "tab:red", 2: "tab:blue"}
    names = {1: "fundamental", 2: "2nd harmonic"}
    for k, o in enumerate(d.orders):
        if o in colors:
            ax.plot(d.t, d.component_rates[k], color=colors[o], lw=1.2, label=names[o])
    ax.axvline(d.storage_time, color="0.35", ls="--", lw=1.0, label=f"storage time Δt = {d.storage_time:.2f} s")
    t0, t1 = d.mean_interval
    ax.hlines(d.mean_rate, t0, t1, color="tab:green", lw=2.0,
              label=f"mean decay rate after Δt = {d.mean_rate:.3f} 1/s")
    ax.axhline(0.0, color="0.6", lw=0.6)
    if tmax is None:
        tmax = min(float(d.t[-1]), 1.1 * t1 + 2.0)
    ax.set_xlim(0, tmax)
    if ylim is None:
        vals = np.concatenate([d.rate[np.isfinite(d.rate)]] +
                              [r[np.isfinite(r)] for r in d.component_rates])
        vals = vals[(d.t[: vals.size] <= tmax)] if vals.size == d.t.size else vals
        lo, hi = (np.nanpercentile(vals, [1, 99]) if vals.size else (-1.0, 1.0))
        pad = 0.1 * (hi - lo + 1e-9)
        ylim = (min(lo - pad, -0.05), hi + pad)
    ax.set_ylim(*ylim)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("instantaneous decay rate (1/s)")
    ax.grid(alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="outside right upper", fontsize=8, frameon=False)
    if title:
        ax.set_title(title, fontsize=10)
    return fig
