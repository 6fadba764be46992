# tbexp: the paper's study. `tbexp case=case2`, `tbexp -m case=case1,case2,case3`.
defaults:
  - tbexp_schema          # structured-config schema: every key below is validated
  - case: case2
  - source: simulated
  - analyzers: default
  - tracking: mlflow
  - _self_

# Every other top-level key (repeats, seed, study, runs_dir, workers, force, timeout, retry_failed,
# lock_wait, progress, figures) takes its default from the schema, where each is stated and
# explained once: tbexp/experiment/config/schema.py (TbexpConfig). Override any on the command
# line (`tbexp repeats=4`) or here.

hydra:
  run:
    dir: ${tbexp.runs_dir:${runs_dir}}/hydra/${now:%Y-%m-%d}/${now:%H-%M-%S}   # under runs_dir (default runs/)
  sweep:
    dir: ${tbexp.runs_dir:${runs_dir}}/hydra/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}    # never built from override values: nothing escapes the sweep dir
  job:
    chdir: false
  callbacks:
    tracking:
      _target_: tbexp.experiment.jobs.callbacks.TrackingCallback
