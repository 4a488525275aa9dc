# @package _global_
# Contact-stability map: the largest stable force gain K_P vs control rate and environment stiffness, all gains
# and stiffnesses of one rate in one batch (scripts/exp_stability_map.py)
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robot: ur10
q0: [0.0, -1.2, 1.6, -1.97, -1.5708, 0.0]
rates_hz: [83.3, 100.0, 125.0, 500.0]   # KR16, LWA4P, UR10, UR10e
stiffness_range: [1.0e3, 1.0e6]         # [N/m] effective contact stiffness (surface in series with structure), log-spaced
n_stiffness: 40
gain_range: [1.0e-3, 10.0]              # K_P of f_c = K_P f_n (eq. 4.8), log-spaced
n_gains: 50
duration: 4.0          # [s] per rate (low gains need many cycles to reach the surface and settle)
target_force: 10.0     # [N] pressing down (f_n = f^d - f, eq. 4.10)
start_gap: 0.0005      # [m]
dt: 0.01               # [s] virtual time step
servo: {bandwidth_hz: 20.0, damping_ratio: 1.0, substeps: 4, latency_cycles: 1}
force_noise: 0.1
settle_tol: 1.0        # [N] |f - f_d| below this over the whole settle window counts as stable
settle_window: 0.5     # [s] the final part of the run that is judged
smoke: false           # true: 6 x 4 grid, 0.3 s, two rates
hydra:
  run:
    dir: outputs/exp_stability_map/${now:%Y-%m-%d_%H-%M-%S}
