# Case 3 with finite magnets (magpylib): the dipole default's placement (conf/case/case3.yaml)
# with the magnets as finite N42 cylinders. The fixed stacks are the paper's "two pairs of
# magnets, 3 inches apart": each stack two 1/2 in x 1/2 in cylinders (1/2 in dia., 1 in tall),
# axis vertical, centred at the ball magnet's rest height. The ball magnet is a 1/4-in-thick
# disc of 1/2 in diameter under the 2-in ball (arm = L + R_ball + t/2). Their point-dipole
# equivalent has C = 3.71e-7 m^3/s^2 per stack: the dipole default's strength. I = m g L / omega0^2
# with the 2-in steel ball (0.536 kg). Torque tabulated once per configuration (C2 spline).
# Landscape (tbexp.model.landscape): equilibrium +1.061 deg, 0.620 Hz, no hill in front of the
# block (the near field is ~15 % weaker than the dipoles'), critical energy 9.37e-3.
# See docs/case3-magnets.md.
defaults:
  - _base
  - _self_

name: case3_magpylib
description: "Case 3: impacts plus repulsive magnets (finite cylinders, magpylib)"
barrier:
  enabled: true
magnets:
  model: magpylib
  shape: cylinder            # cylinder | cuboid
  stack_diameter: 0.0127     # m, 1/2 in
  stack_height: 0.0127       # m per magnet, 1/2 in
  stack_count: 2             # magnets per stack (a pair)
  stack_polarization: 1.32   # T, N42 remanence
  ball_diameter: 0.0127      # m, 1/2 in
  ball_height: 0.00635       # m, 1/4 in
  ball_polarization: 1.32    # T
  inertia: 0.770             # kg m^2, I = m g L / omega0^2 (m = 0.536 kg)
  offset: 0.024              # s_m, m, from the ball magnet's rest position toward the block
  lateral: 0.0381            # h, m (two stacks 3 in apart)
  vertical: 0.0              # dy, m
  arm: 1.19658               # m, L + R_ball + t/2
  stacks: 2
  ball_moment: radial
  span: 0.6                  # rad, torque table over [-span, span]
  table_points: 2401
  meshing: 64                # cells of the ball magnet in magpylib's force computation
angles_deg: [1.9, 2.3, 2.5, 2.9, 3.3, 4.6, 6.2, 6.9, 8.6, 9.6]
