# @package _global_
# Fig. 5.17: LWA4P free force control pulled into its workspace-limit singularity; FD vs JI/DLS admittance
# (scripts/exp_fig5_17_singularity.py)
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robot: lwa4p
q0: [0.0, 0.5, 1.2, 0.0, 0.8, 0.0]
rate_hz: 100.0
duration: 9.0
pull: [20.0, 0.0, 0.0]       # [N] the person's pull on the handle (base frame)
pull_times: [0.5, 1.5, 8.0, 9.0]   # ramp on, full, release, off (s)
mappings: [fd, ji, dls]
controller: {K_P: 1.0, dt: 0.01, D: [60, 60, 60, 3, 3, 3], integration: accumulating, gamma: 100.0, dls_alpha: 0.1}
force_noise: 0.1
smoke: false                 # true: 1 s
hydra:
  run:
    dir: outputs/exp_fig5_17/${now:%Y-%m-%d_%H-%M-%S}
