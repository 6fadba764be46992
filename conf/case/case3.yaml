# Case 3: Case 2 plus repulsive permanent magnets at the block and under the ball.
# The paper gives no magnet constants: point dipoles (docs/physics.md §5), a starting point.
# Landscape (tbexp.model.landscape): equilibrium +1.104 deg, 0.634 Hz small-amplitude
# frequency, hill top -1.462 deg (0.0095 deg in front of the block), hill energy 1.059e-2,
# impacts from a release at rest from 3.550 deg (1.113e-2). See docs/case3-magnets.md;
# alternatives: case3_hill_in_front, case3_inverse_cube, case3_gaussian.
defaults:
  - _base
  - _self_

name: case3
description: "Case 3: impacts plus repulsive magnets"
barrier:
  enabled: true
magnets:
  model: dipole          # dipole | inverse_cube | gaussian | none
  strength: 3.702e-7     # C = mu0 |mb||ms| / (4 pi I) per stack, m^3/s^2
  offset: 0.024          # s_m, m, from the ball magnet's rest position toward the block
  lateral: 0.0381        # h, m (two stacks 3 in apart)
  vertical: 0.0          # dy, m
  arm: 1.1986            # Lm, m, pivot to the ball magnet
  stacks: 2
  ball_moment: radial    # radial: the ball's magnet turns with the rod (physical) | vertical
angles_deg: [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]
