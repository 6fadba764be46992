"""Per-test figures of the harmonic analyzers: the wavelet spectrum with its ridge, decay rates."""

from __future__ import annotations

import numpy as np

from .style import fast_figure


def wavelet_figure(record, spectrum, ridge=None, *, db: bool = False, floor_db: float = -60.0):
    """θ' above its normalised wavelet spectrum (0–1, or dB), with the fundamental ridge (Fig. 3)."""
    fig = fast_figure((8, 5.2), left=0.09, right=0.9, bottom=0.1, top=0.93)
    gs = fig.add_gridspec(2, 2, height_ratios=(1, 2.2), width_ratios=(40, 1), wspace=0.05, hspace=0.25)
    ax0 = fig.add_subplot(gs[0, 0])
    ax1 = fig.add_subplot(gs[1, 0], sharex=ax0)
    cax = fig.add_subplot(gs[1, 1])
    ax0.plot(record.t, record.omega, color="0.15", lw=0.6)
    ax0.set_ylabel("θ' (rad/s)")
    ax0.grid(alpha=0.3)
    mag = spectrum.magnitude_db(floor_db) if db else spectrum.magnitude
    im = ax1.pcolormesh(spectrum.t, spectrum.frequencies, mag, shading="auto", cmap="jet", rasterized=True,
                        vmin=floor_db if db else 0.0, vmax=0.0 if db else 1.0)
    if ridge is not None:
        amp = np.nan_to_num(ridge.amplitude)
        f = np.where(amp > 0.05 * amp.max(), ridge.frequency, np.nan)  # only where the motion is
        ax1.plot(ridge.t, f, color="white", lw=1.0, ls="--", label="fundamental ridge")
        ax1.legend(loc="upper right", fontsize=8)
    ax1.set_yscale("log")
    ax1.set_ylim(spectrum.frequencies.min(), spectrum.frequencies.max())
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("frequency (Hz)")
    fig.colorbar(im, cax=cax, label="|W| (dB)" if db else "|W| / max")
    meta = record.meta
    ang = meta.get("theta0_nominal_deg", meta.get("theta0_deg"))
    ax0.set_title(f"{meta.get('case', '')}  θ0 = {ang:.3g}°  ({spectrum.wavelet})" if ang is not None else "", fontsize=10)
    nz = np.nonzero(np.abs(record.omega) > 0.02 * np.abs(record.omega).max())[0]
    if nz.size:
        ax0.set_xlim(0, min(record.t[-1], 1.15 * record.t[nz[-1]] + 1))
    return fig


def decay_rate_figure(decay, *, title: str = ""):
    """Instantaneous decay rates −d/dt ln⟨·⟩² of θ' and its harmonics, storage time marked (ED Figs 2, 4)."""
    fig = fast_figure((8, 3.6), left=0.09, bottom=0.14, top=0.9)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(decay.t, decay.rate, color="k", lw=1.3, label="full signal")
    colors = ("tab:red", "tab:blue", "tab:green", "tab:purple")
    for k, order in enumerate(decay.orders):
        lab = "fundamental" if order == 1 else f"harmonic {order}"
        ax.plot(decay.t, decay.component_rates[k], color=colors[k % 4], lw=1.0, label=lab)
    ax.axvline(decay.storage_time, color="0.3", ls="--", lw=0.9, label=f"storage time {decay.storage_time:.2f} s")
    ax.axhline(decay.mean_rate, color="k", ls=":", lw=0.9, label=f"mean decay rate {decay.mean_rate:.3f} 1/s")
    ax.axhline(0.0, color="0.6", lw=0.5)
    fin = decay.rate[np.isfinite(decay.rate)]
    if fin.size:
        hi = np.nanpercentile(np.abs(np.concatenate([fin] + [r[np.isfinite(r)] for r in decay.component_rates])), 98)
        ax.set_ylim(-1.1 * hi, 1.1 * hi)
    end = decay.mean_interval[1] if np.isfinite(decay.mean_interval[1]) else decay.t[-1]
    ax.set_xlim(0, min(decay.t[-1], 1.2 * end))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("instantaneous decay rate (1/s)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    return fig
