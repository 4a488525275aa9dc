# @package _global_
# The "smoke" size shared by the sweeps' *_smoke.yaml: a few iterations and rollouts, for CI.
train:
  iterations: 10
  batch_size: 16
  eval_interval: 5
  checkpoint_interval: 5
  eval_samples: 32
skill:
  stride: 1            # the smoke datasets' demos are shorter than N = 25 network steps at stride 10
  param_budget: 3000
  budget_exceptions: {}
eval:
  rollouts: 3
  batch: 3
  time_limits: [0.2, 0.3]
  record_worlds: 1
