# Case 3 alternative: the dipoles of docs/physics.md §5 with the stacks 4 mm closer to the ball's rest
# position (s_m = 20 mm), so that the hill top stands 0.28 deg in front of the block (the
# default's is 0.0095 deg) and the region between hill and block is a genuine magnetic
# capture well (torque onto the block 0.108 rad/s^2, 19 mu). C is set so that the hill
# energy above the equilibrium is the paper's critical energy, 1.0e-2 (a calibration to the
# paper's quoted number, not to the T-B result). Reproduces the claim only slightly more
# strongly than the default (product excess over Case 1 +0.8..+2.0 % vs +0.4..+2.0 %).
defaults:
  - _base
  - _self_

name: case3_hill_in_front
description: "Case 3 (alternative): dipoles, the hill clearly in front of the block"
barrier:
  enabled: true
magnets:
  model: dipole
  strength: 3.923e-7     # C per stack, m^3/s^2 (hill energy = 1.0e-2)
  offset: 0.020          # s_m, m
  lateral: 0.0381        # h, m (two stacks 3 in apart)
  vertical: 0.0          # dy, m
  arm: 1.1986            # Lm, m
  stacks: 2
  ball_moment: radial
angles_deg: [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]
