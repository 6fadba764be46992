"""Signal analysis of a free response: the time-bandwidth (T-B) chain of the paper.

Pure functions on numpy arrays (docs/physics.md §3, paper eq. (2), appendix A3):
:func:`envelope`, :func:`rms_bandwidth`, :func:`storage_time`, :func:`tb_product`,
:func:`time_bandwidth` and :func:`velocity_acceleration`.
"""

from ._fitting import lowpass, noise_level, spectral_peak, turning_points
from .bandwidth import rms_bandwidth, rms_bandwidth_moments
from .decay import HarmonicDecay, energy_share, harmonic_decay, instantaneous_decay_rate, mean_decay_rate
from .differentiate import velocity_acceleration
from .envelope import Envelope, envelope, velocity_maxima
from .eq4 import Eq4Terms, eq4_terms, fit_alphas, spectral_moments
from .harmonics import HarmonicSeparation, Ridge, fundamental_ridge, harmonic_masks, harmonic_ridge, separate_harmonics
from .product import PAPER_NORMALIZATION, TBProduct, TBResult, tb_product, time_bandwidth
from .storage import storage_time

# harmonic analysis: wavelet spectra, harmonic separation, decay rates, eq. (4)
from .wavelet import WaveletSpectrum, inverse_wavelet, morlet_parameters, reconstruction_constant, wavelet_spectrum

__all__ = [
    "rms_bandwidth", "rms_bandwidth_moments", "velocity_acceleration", "Envelope", "envelope", "velocity_maxima",
    "PAPER_NORMALIZATION", "TBProduct", "TBResult", "tb_product", "time_bandwidth", "storage_time",
    "WaveletSpectrum", "inverse_wavelet", "morlet_parameters", "reconstruction_constant", "wavelet_spectrum",
    "HarmonicSeparation", "Ridge", "fundamental_ridge", "harmonic_masks", "harmonic_ridge", "separate_harmonics",
    "HarmonicDecay", "energy_share", "harmonic_decay", "instantaneous_decay_rate", "mean_decay_rate",
    "Eq4Terms", "eq4_terms", "fit_alphas", "spectral_moments",
    "lowpass", "noise_level", "spectral_peak", "turning_points",
]
