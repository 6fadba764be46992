"""RMS bandwidth of an envelope, paper eq. (2), computed exactly for a sampled envelope.

The sampled envelope stands for a continuous function: the **piecewise-linear interpolant
of the samples on its support** ``[t_0, t_{N-1}]``, zero outside. A non-zero first (or last)
sample is therefore a *jump* — the velocity envelope starts at the release with a finite
value, so the jump at ``t = 0`` is real and matters (it carries the 1/ω² tail of the
spectrum). For that function both integrals of eq. (2) are evaluated in closed form, over
the whole real line, with no FFT resolution or truncation error. The result does not
depend on zero padding, and two samplings of the same piecewise-linear function (for
example a sampling and its linear refinement) give the same Δω to rounding. For a smooth
envelope sampled at ``dt`` the only error is the linear interpolation, O((Δω dt)²).

How: with E(ω) = |F{x}|², E is the Fourier transform of the autocorrelation
g(τ) = ∫ x(t) x(t+τ) dt, so by Parseval

    Δω = 2 sqrt( ∫ ω² E² dω / ∫ E² dω ) = 2 sqrt( ∫ g'(τ)² dτ / ∫ g(τ)² dτ ).

For the piecewise-linear x, g is a piecewise cubic on the lag grid, g' a piecewise quadratic
(with the jumps of x as delta functions in x'). Both are finite sums of shifted kernels
weighted by discrete cross-correlations of the per-interval coefficient sequences; the two
integrals are banded quadratic forms of those correlations whose (3-tap) Gram coefficients
are exact integrals of polynomials (computed once by Gauss–Legendre quadrature, exact for
these degrees). g' is built from the correlation of x with its own derivative x', never by
differencing g, so no precision is lost for slowly decaying envelopes.

Three evaluations of the same closed form:

- ``method="spectral"`` (default): the FFT form below with ``pad = 2``, its spectral sums
  in one compiled (numba) pass over the one spectrum of the envelope: O(N log N) time and
  O(N) memory with a small constant (:mod:`tbexp.signal._spectral`);
- ``method="autocorrelation"`` (docs/physics.md §3, the autocorrelation form): the correlations in the time
  domain (from one zero-padded FFT of the envelope; the ones with the two end jumps written
  down directly), then the banded quadratic forms by dot products;
- ``method="fft"``: the FFT form — spectra of the coefficient sequences zero padded to at
  least 2N + 2 points (×``pad``), where the circular correlation equals the linear one,
  and the quadratic forms as spectral sums weighted by the Gram symbols (the folded
  ∫E² and ∫ω²E² integrals).

A third, slow evaluation with every correlation from ``scipy.signal.correlate``
(``_forms_reference``) backs the tests.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._lazy import scipy_fft as _fft

if TYPE_CHECKING:
    from .envelope import Envelope

__all__ = ["rms_bandwidth", "rms_bandwidth_moments"]

# --- the exact Gram tables -------------------------------------------------------------
# Basis on one unit interval u in [0, 1): A = 1 - u, B = u (the linear piece), C = 1 (its
# slope), D = delta(u) (a jump at the interval's left node).
_FUNCS = {
    "A": lambda u: 1.0 - u,
    "B": lambda u: u,
    "C": lambda u: np.ones_like(u),
}
_G0_PAIRS = (("A", "A"), ("A", "B"), ("B", "A"), ("B", "B"))  # x ⋆ x  -> g
_G1_PAIRS = (("A", "C"), ("A", "D"), ("B", "C"), ("B", "D"))  # x ⋆ x' -> g'
_SHIFTS = np.arange(-1, 2)  # the kernels live on [-1, 1]: lags -1, 0, 1 overlap


def _kernel(pair: tuple[str, str], s: float) -> float:
    """K_XY(s) = ∫ F_X(u) F_Y(u + s) du, support s in [-1, 1]."""
    fx = _FUNCS[pair[0]]
    if pair[1] == "D":  # ∫ F_X(u) δ(u + s) du = F_X(-s) for -s in [0, 1)
        return float(fx(np.array(-s))) if -1.0 < s <= 0.0 else 0.0
    fy = _FUNCS[pair[1]]
    lo, hi = max(0.0, -s), min(1.0, 1.0 - s)
    if hi <= lo:
        return 0.0
    x, w = np.polynomial.legendre.leggauss(4)
    u = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
    return float(0.5 * (hi - lo) * np.sum(w * fx(u) * fy(u + s)))


def _gram_by_quadrature(which: int) -> np.ndarray:
    """Gram[c1, c2, d] = ∫ K_c1(s) K_c2(s - d) ds, d in -1..1, by Gauss–Legendre quadrature.

    Exact up to rounding (the integrands are polynomials of degree ≤ 6 on each unit
    interval); the tables :data:`_GRAM0`, :data:`_GRAM1` are these numbers as fractions
    (the tests check them against this function).
    """
    pairs = _G0_PAIRS if which == 0 else _G1_PAIRS
    x, w = np.polynomial.legendre.leggauss(8)  # degree ≤ 6 per unit interval: exact
    nodes = 0.5 * (x + 1.0)
    out = np.zeros((len(pairs), len(pairs), len(_SHIFTS)))
    for i, p1 in enumerate(pairs):
        for j, p2 in enumerate(pairs):
            for m, d in enumerate(_SHIFTS):
                total = 0.0
                for left in (-1.0, 0.0):  # K_p1 lives on [-1, 0] and [0, 1]
                    s = left + nodes
                    k1 = np.array([_kernel(p1, v) for v in s])
                    k2 = np.array([_kernel(p2, v - d) for v in s])
                    total += 0.5 * np.sum(w * k1 * k2)
                out[i, j, m] = total
    return out


def _table(rows: Sequence[Sequence[Sequence[str]]]) -> np.ndarray:
    from fractions import Fraction

    out = np.array([[[float(Fraction(v)) for v in cell] for cell in row] for row in rows])
    out.setflags(write=False)
    return out


# Gram[c1, c2, d + 1] for the pairs _G0_PAIRS (x ⋆ x) and _G1_PAIRS (x ⋆ x'), lags d = -1..1.
_GRAM0 = _table(
    [
        [("29/5040", "11/210", "29/5040"), ("13/630", "11/280", "1/840"), ("1/840", "11/280", "13/630"), ("29/5040", "11/210", "29/5040")],
        [("1/840", "11/280", "13/630"), ("29/5040", "11/210", "29/5040"), ("1/5040", "2/105", "5/112"), ("1/840", "11/280", "13/630")],
        [("13/630", "11/280", "1/840"), ("5/112", "2/105", "1/5040"), ("29/5040", "11/210", "29/5040"), ("13/630", "11/280", "1/840")],
        [("29/5040", "11/210", "29/5040"), ("13/630", "11/280", "1/840"), ("1/840", "11/280", "13/630"), ("29/5040", "11/210", "29/5040")],
    ]
)
_GRAM1 = _table(
    [
        [("1/30", "11/60", "1/30"), ("0", "1/8", "1/8"), ("1/120", "3/20", "11/120"), ("0", "1/24", "5/24")],
        [("1/8", "1/8", "0"), ("0", "1/3", "0"), ("1/24", "5/24", "0"), ("0", "1/6", "0")],
        [("11/120", "3/20", "1/120"), ("0", "5/24", "1/24"), ("1/30", "11/60", "1/30"), ("0", "1/8", "1/8")],
        [("5/24", "1/24", "0"), ("0", "1/6", "0"), ("1/8", "1/8", "0"), ("0", "1/3", "0")],
    ]
)


def _gram(which: int) -> np.ndarray:
    return _GRAM0 if which == 0 else _GRAM1


# --- coefficient sequences --------------------------------------------------------------


def _sequences(x: np.ndarray) -> dict[str, np.ndarray]:
    """Per-interval coefficients of the piecewise-linear x on its support, length N each."""
    n = len(x)
    p = np.zeros(n)
    q = np.zeros(n)
    p[: n - 1] = x[:-1]  # value at the left node of interval k
    q[: n - 1] = x[1:]  # value at the right node of interval k
    jumps = np.zeros(n)  # jump of x at node k: +x_0 at the start, -x_{N-1} at the end
    jumps[0] += x[0]
    jumps[n - 1] -= x[-1]
    return {"A": p, "B": q, "C": q - p, "D": jumps}


def _check(envelope: ArrayLike | Envelope, dt: float | None) -> tuple[np.ndarray, float]:
    from .envelope import Envelope

    if isinstance(envelope, Envelope):
        if dt is None:
            dt = envelope.dt
        elif not np.isclose(dt, envelope.dt, rtol=1e-9, atol=0.0):
            raise ValueError(f"dt={dt!r} disagrees with the envelope's own grid step {envelope.dt!r}")
        envelope = envelope.values
    x = np.asarray(envelope, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"envelope must be one-dimensional, got shape {x.shape}")
    if dt is None:
        raise TypeError("rms_bandwidth: dt is required for a plain array envelope")
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    if not np.all(np.isfinite(x)):
        raise ValueError("envelope contains non-finite values")
    if x.size < 2:
        raise ValueError(f"envelope needs at least 2 samples, got {x.size}")
    # Exact zeros outside the support carry nothing: keep one zero on each side (so a ramp
    # from zero stays a ramp, not a jump) and drop the rest; the work is O(support).
    nz = np.flatnonzero(x)
    if nz.size == 0:
        raise ValueError("envelope is identically zero: the bandwidth is undefined")
    lo = max(int(nz[0]) - 1, 0)
    hi = min(int(nz[-1]) + 2, x.size)
    return x[lo:hi], dt


def _lagged_products_time(corr: np.ndarray) -> np.ndarray:
    """L[i, j, d] = Σ_k R_i[k] R_j[k + d] for the rows R_i of ``corr``, d in -2..2."""
    n = corr.shape[1]
    out = np.empty((corr.shape[0], corr.shape[0], len(_SHIFTS)))
    for m, d in enumerate(_SHIFTS):
        if d >= 0:
            out[:, :, m] = corr[:, : n - d] @ corr[:, d:].T
        else:
            out[:, :, m] = corr[:, -d:] @ corr[:, : n + d].T
    return out


def _forms_from_correlations(corr0: np.ndarray, corr1: np.ndarray) -> tuple[float, float]:
    return (
        float(np.sum(_gram(0) * _lagged_products_time(corr0))),
        float(np.sum(_gram(1) * _lagged_products_time(corr1))),
    )


def _forms_autocorrelation(x: np.ndarray) -> tuple[float, float]:
    """The correlations R_c[k], k = -(N-1)..N-1, in the time domain, then the Gram forms.

    The three dense correlations come from one FFT of x (zero padded to ≥ 2N + 2, so the
    circular correlation is the linear one); the ones with the jump sequence D (two
    non-zeros) are written down directly.
    """
    n = x.size
    m = _fft().next_fast_len(2 * n + 2, real=True)
    ps, qs = _spectra_pq(x, m)

    def corr(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # Σ_n a_n b_{n+k} for k = -(n-1)..(n-1)
        c = _fft().irfft(np.conj(a) * b, m)
        return np.concatenate([c[m - (n - 1):], c[:n]])

    r_pp, r_pq, r_qq = corr(ps, ps), corr(ps, qs), corr(qs, qs)
    r_qp = r_pq[::-1]
    seq = _sequences(x)
    zeros = np.zeros(n - 1)

    def corr_jumps(a: np.ndarray) -> np.ndarray:  # Σ_n a_n D_{n+k}, D = x_0 at node 0 and -x_{N-1} at node N-1
        rev = a[::-1]
        return x[0] * np.concatenate([rev, zeros]) - x[-1] * np.concatenate([zeros, rev])

    corr0 = np.array([r_pp, r_pq, r_qp, r_qq])  # _G0_PAIRS: AA, AB, BA, BB
    corr1 = np.array([r_pq - r_pp, corr_jumps(seq["A"]), r_qq - r_qp, corr_jumps(seq["B"])])  # AC, AD, BC, BD
    return _forms_from_correlations(corr0, corr1)


def _forms_reference(x: np.ndarray) -> tuple[float, float]:
    """Same forms, every correlation by ``scipy.signal.correlate`` (for the tests)."""
    from scipy.signal import correlate as _correlate  # lazy: scipy.signal is slow to import

    seq = _sequences(x)
    corrs = []
    for pairs in (_G0_PAIRS, _G1_PAIRS):
        # R_c[k] = Σ_n X_n Y_{n+k}: correlate(Y, X)[k + N - 1].
        corrs.append(np.array([_correlate(seq[b], seq[a], mode="full") for a, b in pairs]))
    return _forms_from_correlations(*corrs)


def _spectra_pq(x: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """rfft (length m) of p_k = x_k and q_k = x_{k+1} (k = 0..N-2, zero at k = N-1)."""
    n = x.size
    nf = m // 2 + 1
    xhat = _fft().rfft(x, m)
    e1 = np.exp(2j * np.pi * np.arange(nf) / m)  # e^{iθ}, θ = 2π f / M
    tail = x[-1] * np.exp(-2j * np.pi * np.arange(nf) * ((n - 1) / m))  # x_{N-1} e^{-iθ(N-1)}
    return xhat - tail, e1 * (xhat - x[0])


def _forms_fft(x: np.ndarray, pad: int) -> tuple[float, float]:
    n = x.size
    m = _fft().next_fast_len(max(pad * n, 2 * n + 2), real=True)  # no circular wrap
    nf = m // 2 + 1
    e1 = np.exp(2j * np.pi * np.arange(nf) / m)  # e^{iθ}, θ = 2π f / M
    # Spectra of the coefficient sequences of `_sequences`, from the one FFT of x:
    p_hat, q_hat = _spectra_pq(x, m)
    spec = {"A": p_hat, "B": q_hat}
    tail = x[-1] * np.exp(-2j * np.pi * np.arange(nf) * ((n - 1) / m))
    spec["C"] = spec["B"] - spec["A"]
    spec["D"] = x[0] - tail
    weight = np.full(nf, 2.0)  # rfft: the negative frequencies are the conjugates
    weight[0] = 1.0
    if m % 2 == 0:
        weight[-1] = 1.0
    # Σ_k R_i[k] R_j[k+d] = (1/M) Σ_f conj(R̂_i) R̂_j e^{2πi f d/M}  (discrete Parseval)
    kernel = np.stack([np.conj(e1), np.ones(nf), e1], axis=1)  # d = -1, 0, 1
    kernel *= weight[:, None]
    out = []
    for which, pairs in ((0, _G0_PAIRS), (1, _G1_PAIRS)):
        gram = _gram(which)
        rhat = np.array([np.conj(spec[a]) * spec[b] for a, b in pairs])  # spectra of R_c
        k = len(pairs)
        iu, ju = np.triu_indices(k)
        # G_ji(d) = G_ij(-d), so the (j, i) term equals the (i, j) one: 10 of the 16.
        cross = np.conj(rhat[iu]) * rhat[ju]
        lagged = np.real(cross @ kernel) / m
        factor = np.where(iu == ju, 1.0, 2.0)
        out.append(float(np.sum(factor[:, None] * gram[iu, ju] * lagged)))
    return out[0], out[1]


def _forms_spectral(x: np.ndarray) -> tuple[float, float]:
    """The FFT form (``pad = 2``) in one compiled pass over one spectrum: lean in memory."""
    from ._spectral import spectral_forms

    n = x.size
    m = _fft().next_fast_len(2 * n + 2, real=True)
    xhat = _fft().rfft(x, m)
    q0, q1 = spectral_forms(xhat, float(x[0]), float(x[-1]), n, m, _GRAM0, _GRAM1)
    return float(q0), float(q1)


_METHODS = ("spectral", "autocorrelation", "fft")


def _have_numba() -> bool:
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def rms_bandwidth_moments(envelope: ArrayLike | Envelope, dt: float | None = None, *, method: str = "spectral",
                          pad: int = 2) -> tuple[float, float]:
    """The two integrals of eq. (2): ``(∫ E² dω / 2π, ∫ ω² E² dω / 2π)``.

    Parameters
    ----------
    envelope, dt, method, pad : numpy.ndarray or Envelope, float, str, int
        As :func:`rms_bandwidth`.

    Returns
    -------
    (float, float)
        ``∫ g(τ)² dτ`` and ``∫ g'(τ)² dτ`` (Parseval: the spectral integrals over 2π),
        in units of [envelope]⁴ s³ and [envelope]⁴ s.

    Examples
    --------
    >>> import numpy as np
    >>> g0, g1 = rms_bandwidth_moments(np.exp(-0.1 * np.arange(0.0, 300.0, 0.01)), 0.01)
    >>> round(float(2 * np.sqrt(g1 / g0)), 6)  # Δω = λ = 0.2 for e^{-λt/2}
    0.2

    References
    ----------
    Mojahed, Tsakmakidis, Bergman, Vakakis, eq. (2); docs/physics.md §3.
    """
    x, dt = _check(envelope, dt)
    if method == "spectral" and not _have_numba():
        method = "autocorrelation"
    if method == "spectral":
        q0, q1 = _forms_spectral(x)
    elif method == "autocorrelation":
        q0, q1 = _forms_autocorrelation(x)
    elif method == "fft":
        if int(pad) < 2:
            raise ValueError(f"pad must be at least 2 (zero padding ×2), got {pad!r}")
        q0, q1 = _forms_fft(x, int(pad))
    else:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    return dt**3 * q0, dt * q1


def rms_bandwidth(envelope: ArrayLike | Envelope, dt: float | None = None, *, method: str = "spectral",
                  pad: int = 2) -> float:
    """RMS bandwidth Δω of an envelope (rad/s), paper eq. (2).

    Δω = 2 sqrt( ∫ ω² E(ω)² dω / ∫ E(ω)² dω ), E(ω) = |F{⟨θ'⟩}(ω)|², both integrals over the
    whole real line, evaluated exactly for the piecewise-linear interpolant of the samples
    on their support (zero outside; a non-zero end sample is a jump). See the module notes.

    Parameters
    ----------
    envelope : numpy.ndarray or Envelope
        The envelope samples on a uniform grid starting at the start of its support (for the
        T-B analysis: the release, t = 0), or an :class:`~tbexp.signal.envelope.Envelope`
        (its own grid is used; ``dt`` may then be omitted).
    dt : float
        Sampling interval (s).
    method : str
        ``"spectral"`` (default: the FFT form's spectral sums in one compiled pass, memory
        of one spectrum; the autocorrelation method if numba is missing),
        ``"autocorrelation"`` (time-domain correlations and banded Gram forms) or ``"fft"``
        (spectral sums in numpy, zero padded ×``pad`` ≥ 2). All give the same number to
        rounding (about 1e-12 relative).
    pad : int
        Zero-padding factor of the ``"fft"`` method (≥ 2; the result does not depend on it).

    Returns
    -------
    float
        Δω in rad/s (units of 1/[dt]).

    Raises
    ------
    ValueError
        Non-uniform input shapes, non-finite values, an identically zero envelope, bad
        ``dt``/``method``/``pad``.

    Examples
    --------
    >>> import numpy as np
    >>> dt = 1 / 240
    >>> round(rms_bandwidth(np.exp(-0.05 * np.arange(0.0, 1600.0, dt) / 2), dt), 6)  # λ
    0.05
    >>> T = 10.0  # the ramp 1 − t/T: Δω = 2√(56/11)/T
    >>> round(rms_bandwidth(np.clip(1 - np.arange(0.0, 12.0, dt) / T, 0, None), dt) * T, 5)
    4.51261

    References
    ----------
    Mojahed, Tsakmakidis, Bergman, Vakakis, eq. (1)–(2) (Δω = λ for the envelope
    e^{-λt/2}); docs/physics.md §3 (autocorrelation form, closed forms).
    """
    m0, m1 = rms_bandwidth_moments(envelope, dt, method=method, pad=pad)
    if not m0 > 0:
        raise ValueError("envelope has zero energy: the bandwidth is undefined")
    return float(2.0 * np.sqrt(max(m1, 0.0) / m0))
