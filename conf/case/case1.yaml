# Case 1: no impacts (the barrier is out of reach), friction and viscous damping only.
defaults:
  - _base
  - _self_

name: case1
description: "Case 1: no impacts"
# initial angles (degrees): the Case 2 grid plus the identification (6) and validation (15) tests
angles_deg: [0.7, 1.0, 1.2, 1.5, 3.3, 5.1, 6.0, 6.9, 8.6, 9.6, 11.2, 15.0]
