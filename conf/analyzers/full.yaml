# The T-B analysis plus the harmonic analysis of appendix A1 (wavelet spectrum, harmonic
# separation, decay rates, eq. 4): ~0.3 s more per test.
run: [envelope, bandwidth, storage_time, tb_product, input_energy, impacts, wavelet, harmonics]
params:
  envelope:
    min_separation: 0.75
    min_height: 0.01
    left: spline
    max_gap: 4.0
    extrapolated_warning: 0.1
  tb_product:
    normalization: 1.75
  wavelet:
    wavelet: cmor1.5-1.0
    fmin: 0.05
    fmax: 20.0
  harmonics:
    n_harmonics: 2
    wavelet: cmor8-1.0
