# @package _global_
# The widest tunable range: maximise the sub-impact product at 1e-2 AND minimise the product
# above impact at 3e-2, with NSGA-II (a Pareto front; objective.kind: range).
#   tbexp -m +experiment=optimize_case3_range hydra.sweeper.n_trials=60
defaults:
  - optimize_case3
  - _self_

study: optimize_case3_range
objective:
  kind: range
hydra:
  sweeper:
    direction: [maximize, minimize]
    study_name: optimize_case3_range
    sampler:
      _target_: optuna.samplers.NSGAIISampler
      seed: 0
      population_size: 10
