# @package _global_
# Fig. 5.15: sparse waypoints, FD vs JT interpolation to the corners of a square (scripts/exp_fig5_15_waypoints.py)
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robot: ur10
q0: [0.0, -1.2, 1.6, -1.97, -1.5708, 0.0]   # start configuration (rad), tool pointing down
square_side: 0.4        # [m] side of the square in the robot's y-z plane, centred at the start position
steps_per_corner: 100   # controller steps towards each fixed corner (thesis: 1000; 100 keeps the run ~2 min on 2 cores)
iterations: 50          # internal iterations per step (thesis: 50)
dt: 0.1                 # [s] virtual time step (thesis: 0.1 s)
K: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]   # stiffness of f_n = K dx (eq. 4.9): ~10 e-folds per corner over 100 x 50 iterations
gamma: 100.0
mappings: [fd, jt]
smoke: false            # true: 20 steps per corner, 5 iterations (tests)
hydra:
  run:
    dir: outputs/exp_fig5_15/${now:%Y-%m-%d_%H-%M-%S}
