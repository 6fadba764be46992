# Case 3 alternative: the plain repulsive C/r^3 of docs/physics.md §1 in the ball magnet's
# horizontal position x = Lm sin(theta): V = k / ((x - x_m)^2 + h^2)^(3/2). The constants are
# the default dipoles' (k = 2 stacks x 3.702e-7, x_m = -s_m, h = 3 in / 2, Lm): the planar
# limit of the docs/physics.md §5 model (vertical moments, no vertical offset, the arc's rise neglected).
defaults:
  - _base
  - _self_

name: case3_inverse_cube
description: "Case 3 (alternative): plain C/r^3 in the horizontal position"
barrier:
  enabled: true
magnets:
  model: inverse_cube
  strength: 7.404e-7     # k, m^3/s^2 (two stacks of C = 3.702e-7)
  position: -0.024       # x_m, m (toward the block)
  height: 0.0381         # h, m
  length: 1.1986         # Lm, m: the ball magnet's arm
angles_deg: [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]
