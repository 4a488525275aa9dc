# @package _global_
# Fig. 5.16: a target moving around the square at 0.2 m/s sampled at 100 Hz, k_p swept (scripts/exp_fig5_16_tracking.py)
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robot: ur10
q0: [0.0, -1.2, 1.6, -1.97, -1.5708, 0.0]
square_side: 0.4      # [m], y-z plane, first corner at the start position
speed: 0.2            # [m/s] (thesis: 0.2 m/s)
sample_rate: 100.0    # [Hz] target sampling = controller steps per second (thesis: 100 Hz)
iterations: 10        # internal iterations per step (thesis: 10)
dt: 0.1               # [s] virtual time step (thesis: 0.1 s)
k_p: [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0]   # K_P = k_p diag(1,1,1,0.1,0.1,0.1), one robot per value, one batch
K: 1.0                # stiffness of f_n = K dx (eq. 4.9); the gain sweep is on K_P
gamma: 100.0
smoke: false          # true: first 0.5 s of the lap
hydra:
  run:
    dir: outputs/exp_fig5_16/${now:%Y-%m-%d_%H-%M-%S}
