"""The FFT form of eq. (2)'s two integrals in one compiled pass over the spectrum (numba).

Same closed form as :func:`tbexp.signal.bandwidth._forms_fft` with ``pad = 2``: for every
frequency f of the M-point rfft of the envelope (M ≥ 2N + 2, no circular wrap), the
spectra of the coefficient sequences (A, B, C = B − A, D), their pair products R̂, and the
Hermitian Gram forms Σ_ij conj(R̂_i) R̂_j K_ij(f), K_ij(f) = Σ_d G_ij(d) e^{2πi f d / M}.
Nothing but the one spectrum is stored: memory O(N) with a small constant, time O(N log N)
for the FFT plus O(N) here.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit


@jit
def spectral_forms(xhat: np.ndarray, x0: float, xl: float, n: int, m: int, g0: np.ndarray,
                   g1: np.ndarray) -> tuple[float, float]:
    """(Σ_f w_f R0^H K0 R0, Σ_f w_f R1^H K1 R1) / M for the rfft ``xhat`` of length m//2 + 1."""
    nf = xhat.shape[0]
    # K_ij(f) = G_ij(0) + (G_ij(-1) + G_ij(1)) cos θ + i (G_ij(1) − G_ij(-1)) sin θ, with the
    # off-diagonal pairs counted twice (the form is Hermitian)
    kc = np.empty((2, 4, 4, 3))
    for which in range(2):
        g = g0 if which == 0 else g1
        for i in range(4):
            for j in range(4):
                fac = 1.0 if i == j else 2.0
                kc[which, i, j, 0] = fac * g[i, j, 1]
                kc[which, i, j, 1] = fac * (g[i, j, 0] + g[i, j, 2])
                kc[which, i, j, 2] = fac * (g[i, j, 2] - g[i, j, 0])
    q0 = 0.0
    q1 = 0.0
    r = np.empty(4, dtype=np.complex128)
    two_pi_m = 2.0 * math.pi / m
    for f in range(nf):
        th = two_pi_m * f
        cs = math.cos(th)
        sn = math.sin(th)
        e1 = complex(cs, sn)
        ph = two_pi_m * ((f * (n - 1)) % m)  # the phase reduced exactly (integers)
        tail = xl * complex(math.cos(ph), -math.sin(ph))
        a = xhat[f] - tail
        b = e1 * (xhat[f] - x0)
        ca = a.conjugate()
        cb = b.conjugate()
        w = 2.0
        if f == 0 or (m % 2 == 0 and f == nf - 1):
            w = 1.0
        for which in range(2):
            if which == 0:
                r[0] = ca * a
                r[1] = ca * b
                r[2] = cb * a
                r[3] = cb * b
            else:
                c = b - a
                d = x0 - tail
                r[0] = ca * c
                r[1] = ca * d
                r[2] = cb * c
                r[3] = cb * d
            acc = 0.0
            for i in range(4):
                ci = r[i].conjugate()
                for j in range(i, 4):
                    cr = ci * r[j]
                    acc += cr.real * (kc[which, i, j, 0] + kc[which, i, j, 1] * cs) - cr.imag * kc[which, i, j, 2] * sn
            if which == 0:
                q0 += w * acc
            else:
                q1 += w * acc
    return q0 / m, q1 / m
