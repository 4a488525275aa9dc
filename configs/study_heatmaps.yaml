# Fig. 5.9: mean / std heat maps of the 6x6 Cartesian -> Cartesian mappings: scripts/study_heatmaps.py
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
robots: [ur10, lwa4p, kr16_2]
n_configs: 100000          # configurations sampled uniformly in [-pi, pi] per joint
seed: 0
mappings:                  # {name: ji|jt|dls|sdls|fd, parameters...}; sdls has no matrix
  - {name: ji}
  - {name: jt}
  - {name: dls, alpha: 0.1}
  - {name: fd, gamma: 1.0}
  - {name: fd, gamma: 10.0}
  - {name: fd, gamma: 100.0}
  - {name: fd, gamma: 1000.0}

hydra:
  run:
    dir: outputs/study_heatmaps/${now:%Y-%m-%d_%H-%M-%S}
