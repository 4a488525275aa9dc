# @package _global_
# Shared by every chapter-5.1 sweep: each job trains a skill into its own folder, then evaluates it
# (scripts/eval_skill.py with train_first=true). Jobs run in parallel through the joblib launcher.
defaults:
  - /train_skill
  - /eval_skill
  - _self_               # +size=smoke on the command line: tiny iterations and rollouts (size/smoke.yaml)
  - override /hydra/launcher: joblib

train_first: true
checkpoint: null
progress: false
threads: 1             # one torch thread per job; the launcher runs n_jobs jobs side by side
eval:
  starts: mixed        # Fig. 5.6: 30 mixed-difficulty starts; Fig. 5.4/5.5/5.7 use starts=fixed, 20 rollouts
  rollouts: 100
  batch: 100
  time_limits: [12.0, 20.0]
  record_worlds: 4

hydra:
  mode: MULTIRUN
  # joblib runs as many jobs side by side as there are cores (hydra.launcher.n_jobs=N to choose); the key
  # is not set here because other launchers (submitit, ray) have no n_jobs
  sweep:
    dir: multirun/sweep_${sweep_name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [dataset, size, hydra.sweep.dir]
