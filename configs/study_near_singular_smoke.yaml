defaults:
  - study_near_singular
  - _self_
robots: [ur10]
n_configs: 32
n_particles: 16
iterations: 100
gammas: [1, 100, 10000]
alphas: [1.0, 0.01, 0.0001]
