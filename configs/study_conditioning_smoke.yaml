defaults:
  - study_conditioning
  - _self_
robots: [ur10]
n_configs: 200
gammas: [1, 10, 100]
alphas: [1.0, 0.1, 0.01]
