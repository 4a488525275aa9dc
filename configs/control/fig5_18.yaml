# @package _global_
# Fig. 5.18: UR10 at 125 Hz sliding on a hard surface with f_z = 20 N while a stiffness drives it to a distant
# target (scripts/exp_fig5_18_sliding.py)
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robot: ur10
q0: [0.0, -1.2, 1.6, -1.97, -1.5708, 0.0]   # tool pointing down
rate_hz: 125.0
duration: 14.0          # [s]
contact_gap: 0.01       # [m] start height of the tool above the surface
force_on: 1.0           # [s] the force reference is set at this time ...
target_force: 20.0      # [N] ... pressing down (thesis: 20 N)
target_height: 0.02     # [m] the pose target sits this far above the surface (eq. 4.1 superposition)
slide_start: 6.0        # [s] the distant target is set at this time ...
slide_distance: 0.25    # [m] ... this far along -x
controller: {K: [500, 500, 50, 50, 50, 50], D: [0, 0, 0, 0, 0, 0], K_P: 0.05, dt: 0.01, integration: instantaneous,
             gamma: 100.0}
surface: {stiffness: 2.0e5, series_stiffness: 5.0e4, damping: 50.0, mu_static: 0.35, mu_kinetic: 0.25,
          stribeck_velocity: 0.005, stick_damping: 2.0e4, slip_velocity: 1.0e-4}
servo: {bandwidth_hz: 20.0, damping_ratio: 1.0, substeps: 8, latency_cycles: 1}
force_noise: 0.2        # [N] sensor noise (std)
torque_noise: 0.01      # [N m]
smoke: false            # true: 1.5 s
hydra:
  run:
    dir: outputs/exp_fig5_18/${now:%Y-%m-%d_%H-%M-%S}
