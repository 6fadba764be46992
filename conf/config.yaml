# tbexp: the paper's study. `tbexp case=case2`, `tbexp -m case=case1,case2,case3`.
defaults:
  - tbexp_schema          # structured-config schema: every key below is validated
  - case: case2
  - source: simulated
  - analyzers: default
  - tracking: mlflow
  - _self_

repeats: 8                # tests per angle (the paper: eight)
seed: 0                   # one seed determines a simulated sweep completely
study: paper              # the MLflow experiment is tbexp-<study> unless tracking.experiment is set
runs_dir: null            # default: <launch directory>/runs
workers: 1                # process pool for the tests of one job
force: false              # recompute tests even when cached
timeout: 300              # s per test (source + analyzers); a test past it is recorded as failed; null: no limit
retry_failed: false       # recompute the failed tests found in the cache
lock_wait: 0              # s to wait for a live process that holds this job on this store (0: refuse at once)
progress: true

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
