# @package _global_
# Inverse design of Case 3 with finite magnets (conf/case/case3_magpylib.yaml): the ball
# magnet's size and the stacks' length are searched, with the placement, gap and restitution.
#   tbexp -m +experiment=optimize_case3_magpylib hydra.sweeper.n_trials=40
# Each trial tabulates its magnets' torque once (magpylib, ~1-2 s) before its tests.
defaults:
  - optimize_case3
  - override /case: case3_magpylib
  - _self_

study: optimize_case3_magpylib
objective:
  stack_setback: 0.019   # R_ball - stack radius (1/2-in stacks)
hydra:
  sweeper:
    study_name: optimize_case3_magpylib
    params:
      case.magnets.strength: null                       # (no such field: the moments follow from the sizes)
      case.barrier.clearance: interval(0.015, 0.05)
      case.barrier.restitution: interval(0.3, 0.9)
      case.magnets.stack_count: range(1, 5)          # 1-4 half-inch cylinders per stack
      case.magnets.ball_diameter: interval(0.00635, 0.0254)   # 1/4 in to 1 in
      case.magnets.ball_height: interval(0.0032, 0.0127)      # 1/8 in to 1/2 in
      case.magnets.offset: interval(0.010, 0.040)
      case.magnets.vertical: interval(-0.02, 0.02)
