defaults:
  - study_timing
  - _self_
robots: [ur10]
n_single: 10
batch: 256
batch_repeats: 2
