# The T-B analysis of every test (docs/physics.md §3). Parameters are validated by each analyzer.
run: [envelope, bandwidth, storage_time, tb_product, input_energy, impacts]
params:
  envelope:
    min_separation: 0.75   # s between maxima of |theta'|
    min_height: 0.01       # rad/s
    left: spline           # spline (the paper) | hold | linear
    max_gap: 4.0           # maxima after a gap > 4x the median spacing: the motion has ended
    extrapolated_warning: 0.1  # measured record, no case: warn when >10 % of the envelope lies past its end
  tb_product:
    normalization: 1.75    # the paper's factor
