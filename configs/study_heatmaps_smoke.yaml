# Small, fast variant of study_heatmaps (tests, quick checks)
defaults:
  - study_heatmaps
  - _self_
robots: [ur10]
n_configs: 2000
