# Fig. 5.11: median condition number (Tukey outliers excluded) of J[]: FD vs gamma, DLS vs alpha
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
robots: [ur10, lwa4p, kr16_2]
n_configs: 1000
seed: 0
gammas: [1, 2, 3, 5, 7.5, 10, 15, 20, 30, 50, 75, 100, 150, 200, 300, 500, 750, 1000]
alphas: [1.0, 0.75, 0.5, 0.3, 0.2, 0.15, 0.1, 0.075, 0.05, 0.03, 0.02, 0.01, 0.005, 0.002, 0.001]
target_kappa: 2.0          # level reported as "evades ill-conditioning"

hydra:
  run:
    dir: outputs/study_conditioning/${now:%Y-%m-%d_%H-%M-%S}
