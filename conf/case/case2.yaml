# Case 2: a rigid steel block on one side at a 3 cm clearance (barrier angle ~1.47 deg).
defaults:
  - _base
  - _self_

name: case2
description: "Case 2: impacts at a 3 cm barrier"
barrier:
  enabled: true
angles_deg: [0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.9, 8.6, 9.6, 11.2]
