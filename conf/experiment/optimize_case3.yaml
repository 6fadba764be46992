# @package _global_
# Inverse design of Case 3 (point-dipole magnets) with Optuna (TPE) through Hydra:
#   tbexp -m +experiment=optimize_case3                       (40 trials, 2 at a time, joblib: one per core)
#   tbexp -m +experiment=optimize_case3 hydra.sweeper.n_trials=60   (resumes the same study)
# Objective (tbexp.design.objective): the normalised product at E = 1e-2 on the sub-impact side,
# maximised. Each trial is a noise-free simulated study over the angle grid below; trials are
# MLflow runs under the sweep run, which also gets the study's figures (docs/design.md).
# The study is stored in runs/optuna.db: a rerun after a crash or kill -9 resumes it.
defaults:
  - override /case: case3
  - override /hydra/sweeper: tbexp_optuna
  - override /hydra/launcher: joblib

study: optimize_case3
repeats: 1
source:
  noise:
    enabled: false
figures:
  per_angle: false
  curve_points: 0
tracking:
  log_tests: false
  experiment: tbexp-optimize
case:
  # the T-B curve of each trial; the app adds the release angles of objective.energy and
  # objective.energy_above for each design (tbexp.design.objective.with_target_angles)
  angles_deg: [2.0, 3.0, 4.5, 6.0, 9.0]
objective:
  kind: sub_impact         # sub_impact (maximise) | above_impact (minimise) | range (both)
  energy: 1.0e-2           # J kg^-1 m^-2, the sub-impact target
  energy_above: 3.0e-2     # the above-impact target
  penalty_sub: 0.0         # designs that impact below 1e-2
  penalty_above: 2.0       # designs that do not impact at 3e-2
  stack_setback: 0.019     # m: offset <= clearance + R_ball - stack radius (stacks in front of the block)
  trial: null              # set by the sweeper
  study: null

hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/hydra/optimize/${hydra.sweeper.study_name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  sweeper:
    direction: maximize
    study_name: optimize_case3
    n_trials: 40
    n_jobs: 2
    sampler:
      _target_: optuna.samplers.TPESampler   # any optuna.samplers class; its keyword arguments below
      seed: 0
    params:
      # physical bounds: a 1-5 cm gap; steel-on-steel restitution; C up to ~2x a 1/2-in pair
      # (C = mu0 |mb||ms| / (4 pi I) per stack); stacks 1-4 cm from the ball magnet toward the
      # block (and in front of its face: objective.stack_setback), +-2 cm in height
      case.barrier.clearance: interval(0.015, 0.05)
      case.barrier.restitution: interval(0.3, 0.9)
      case.magnets.strength: interval(0.0, 8.0e-7)
      case.magnets.offset: interval(0.010, 0.040)
      case.magnets.vertical: interval(-0.02, 0.02)
