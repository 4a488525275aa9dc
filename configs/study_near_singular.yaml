# Fig. 5.12 / 5.13: relative manipulability / instability over near-singular configurations found by PSO
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
robots: [ur10, lwa4p, kr16_2]
n_configs: 1000            # one swarm per configuration
seed: 0
det_fraction: 1.0e-3       # near-singular: |det J| <= det_fraction * median |det J| of random configurations
n_particles: 24
iterations: 120
gammas: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 1.0e4, 1.0e5, 1.0e6]
alphas: [1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001, 0.0005, 0.0002, 0.0001]

hydra:
  run:
    dir: outputs/study_near_singular/${now:%Y-%m-%d_%H-%M-%S}
