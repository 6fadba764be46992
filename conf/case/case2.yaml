# Case 2: a rigid steel block on one side at a 3 cm clearance (barrier angle ~1.47 deg).
name: case2
description: "Case 2: impacts at a 3 cm barrier"
stiffness: linear
omega0: 2.8247
viscous: 0.0056
friction: 0.0056
length: 1.168
barrier:
  enabled: true
  clearance: 0.03
  restitution: 0.6
  side: -1
  chatter_velocity: 1.0e-6
magnets:
  model: none
angles_deg: [0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.9, 8.6, 9.6, 11.2]
