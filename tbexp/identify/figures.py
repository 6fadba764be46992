"""Figures of an identification (matplotlib ``Figure`` objects; the caller saves them).

- :func:`validation_figure` — like the paper's Extended Data Fig. 6: (a) measured θ(t)
  (black solid) vs the model (red dashed), (b) their Fourier spectra, (c), (d) the wavelet
  spectra of both (:func:`tbexp.signal.wavelet_spectrum`).
- :func:`fit_figure` — the identification fit and its residuals.
- :func:`restitution_figure` — r per impact against the impact velocity.

No pyplot: figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas, so
nothing is shown and no global state is touched.

References
----------
Paper appendix A4 and Extended Data Fig. 6.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["validation_figure", "fit_figure", "restitution_figure", "fourier_spectrum"]


def _figure(figsize):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def fourier_spectrum(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum |F{y}| (frequency in Hz, amplitude in y's units).

    Normalised so that a tone A cos(2πft) spanning the record gives A at f.
    """
    y = np.asarray(y, float) - np.mean(y)
    dt = float(t[1] - t[0])
    n = len(y)
    spec = 2.0 * np.abs(np.fft.rfft(y)) / n
    return np.fft.rfftfreq(n, dt), spec


def validation_figure(validation, *, title: str | None = None, fmax: float = 3.0, wavelet: bool = True,
                      measured_label: str = "experiment"):
    """Extended Data Fig. 6: measured vs model response, spectra and wavelet spectra.

    Parameters
    ----------
    validation:
        A :class:`~tbexp.identify.goodness.GoodnessOfFit` (its ``t``, ``theta_measured``,
        ``theta_model``, ``r2``).
    title:
        Figure title (default: the R²).
    fmax:
        Upper frequency (Hz) of the spectra.
    wavelet:
        Draw panels (c), (d) with ``tbexp.signal.wavelet.wavelet_spectrum`` of θ (normalised
        magnitude, as the paper's wavelet spectra); if the module is absent they are
        replaced by a note.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(validation.t, float)
    t = t - t[0]
    ym = np.degrees(validation.theta_measured)
    yp = np.degrees(validation.theta_model)
    fig = _figure((11, 7.5))
    gs = fig.add_gridspec(2, 2)
    ax = fig.add_subplot(gs[0, 0])
    ax.plot(t, ym, "k-", lw=0.8, label=measured_label)
    ax.plot(t, yp, "r--", lw=0.8, label="model, eq. (5)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("θ (deg)")
    ax.set_title(f"(a) response, R² = {validation.r2:.6f}")
    ax.legend(loc="upper right", fontsize=8)
    ax = fig.add_subplot(gs[0, 1])
    f, sm = fourier_spectrum(t, ym)
    _, sp = fourier_spectrum(t, yp)
    keep = (f > 0) & (f <= fmax)
    ax.semilogy(f[keep], sm[keep], "k-", lw=0.8, label=measured_label)
    ax.semilogy(f[keep], sp[keep], "r--", lw=0.8, label="model")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylim(max(sm[keep].max(), sp[keep].max()) * 1e-6, None)
    ax.set_ylabel("|F{θ}| (deg)")
    ax.set_title("(b) Fourier transform")
    ax.legend(fontsize=8)
    if not wavelet:
        ax = fig.add_subplot(gs[1, :])
        ax.axis("off")
        ax.text(0.5, 0.5, "(c), (d) wavelet spectra not drawn (wavelet=False)", ha="center", va="center")
    else:
        from ..signal import wavelet_spectrum

        fmin = max(0.05, 2.0 / max(t[-1], 1e-9))
        for k, (y, lab) in enumerate(((ym, f"(c) {measured_label}"), (yp, "(d) model"))):
            ws = wavelet_spectrum(t, np.radians(y), fmin=fmin, fmax=fmax)
            ax = fig.add_subplot(gs[1, k])
            step = max(1, len(t) // 2000)
            im = ax.pcolormesh(
                ws.t[::step] - ws.t[0], ws.frequencies, ws.magnitude[:, ::step], shading="auto", cmap="jet", vmin=0, vmax=1
            )
            ax.set_yscale("log")
            ax.set_xlabel("time (s)")
            ax.set_ylabel("frequency (Hz)")
            ax.set_title(f"{lab}: wavelet spectrum of θ (normalised)")
            fig.colorbar(im, ax=ax)
    fig.suptitle(title or f"System identification validation (R² = {validation.r2:.6f})")
    return fig


def fit_figure(ident, record, *, title: str | None = None):
    """The identification fit: measured vs model θ(t) in the fit window, and the residual.

    Parameters
    ----------
    ident:
        An :class:`~tbexp.identify.fit.Identification`.
    record:
        The record it was identified from.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .response import model_response

    t = np.asarray(record.t, float)
    t = t - t[0]
    y = np.asarray(record.theta, float)
    th = model_response(
        t,
        omega0=ident.omega0,
        viscous=ident.viscous,
        friction=ident.friction,
        theta0=ident.theta0,
        offset=ident.offset,
        stiffness=ident.stiffness,
    )
    fig = _figure((10, 6))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, np.degrees(y), "k-", lw=0.7, label="measured")
    ax1.plot(t, np.degrees(th), "r--", lw=0.7, label="identified model")
    for x in ident.window:
        ax1.axvline(x, color="0.6", lw=0.8, ls=":")
    ax1.set_ylabel("θ (deg)")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(t, np.degrees(y - th), "b-", lw=0.5)
    for x in ident.window:
        ax2.axvline(x, color="0.6", lw=0.8, ls=":")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("residual (deg)")
    fig.suptitle(
        title
        or (
            f"ω0 = {ident.omega0:.5f} ± {ident.omega0_std:.2g} rad/s, λ = {ident.viscous:.5f} ± "
            f"{ident.viscous_std:.2g} 1/s, μ = {ident.friction:.5f} ± {ident.friction_std:.2g} rad/s², "
            f"R² = {ident.r2:.5f}"
        ),
        fontsize=9,
    )
    return fig


def restitution_figure(restitution, *, title: str | None = None):
    """r per impact (with its standard uncertainty) against the impact speed |θ'⁻|.

    Parameters
    ----------
    restitution:
        A :class:`~tbexp.identify.restitution.Restitution`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _figure((6, 4))
    ax = fig.subplots()
    v = np.array([abs(i.omega_before) for i in restitution.impacts])
    r = restitution.values
    e = np.array([i.restitution_std for i in restitution.impacts])
    ax.errorbar(v, r, yerr=e, fmt="ko", capsize=3, label="per impact")
    ax.axhline(restitution.mean, color="r", ls="--", label=f"mean {restitution.mean:.3f} ± {restitution.std:.3f} (spread)")
    ax.set_xlabel("|θ'⁻| (rad/s)")
    ax.set_ylabel("r = −θ'⁺/θ'⁻")
    ax.legend(fontsize=8)
    ax.set_title(title or f"restitution, barrier at {math.degrees(restitution.barrier_angle):.3f}°")
    return fig
