# Case 3 alternative: a phenomenological Gaussian hill in theta, V = H exp(-(theta - c)^2 / 2w^2),
# c = -1.2 deg, w = 0.3 deg, H set so the hill energy above the equilibrium is 1.0e-2.
# Without the magnets' long-range tail it barely shifts the equilibrium or stiffens the small
# oscillations, and its deep well between hill and block captures the pendulum at several
# paper angles (3.3-6.9 deg): it does NOT reproduce the paper (docs/case3-magnets.md).
defaults:
  - _base
  - _self_

name: case3_gaussian
description: "Case 3 (alternative): a Gaussian potential hill in theta"
barrier:
  enabled: true
magnets:
  model: gaussian
  height: 0.008204       # H, rad^2/s^2 (J kg^-1 m^-2)
  centre: -0.020944      # c, rad (-1.2 deg)
  width: 0.005236        # w, rad (0.3 deg)
angles_deg: [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]
