# @package _global_
# Design-space study: where is the T-B product tunable above and below unity?
#   tbexp +experiment=design                 (36 jobs: clearance x restitution x magnet strength,
#                                             each over an energy grid; noise-free, one test per angle)
#   tbexp +experiment=design hydra/launcher=joblib hydra.launcher.n_jobs=2
# The sweep run in MLflow holds landscape_<parameter>.png: the normalised product over input energy
# x parameter (the other parameters at their middle values), and comparison.csv with every point.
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
  angles_deg: [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.5, 10.0]

hydra:
  mode: MULTIRUN
  sweeper:
    params:
      case.barrier.clearance: 0.02,0.03,0.04
      case.barrier.restitution: 0.4,0.6,0.8
      case.magnets.strength: 0.0,1.851e-7,3.702e-7,5.553e-7
