# @package _global_
# A small design study (8 jobs, ~1 minute): restitution x magnet strength for Case 3.
defaults:
  - override /case: case3

study: design
repeats: 1
source:
  noise:
    enabled: false
figures:
  per_angle: false
  curve_points: 0
tracking:
  log_tests: false
  experiment: tbexp-design
case:
  angles_deg: [1.5, 2.5, 3.0, 4.0, 6.0, 9.0]

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      case.barrier.restitution: 0.4,0.8
      case.magnets.strength: 0.0,1.851e-7,3.702e-7,5.553e-7
