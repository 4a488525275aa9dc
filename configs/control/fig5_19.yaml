# @package _global_
# Fig. 5.19: KR16 end-effector compliance under human interaction (scripts/exp_fig5_19_compliance.py)
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
robot: kr16_2
q0: [0.0, -1.2, 1.6, 0.0, 1.17, 0.0]
rate_hz: 83.3
pushes:                      # the person's force on the handle (N, base frame) and its ramp times (s)
  - {force: [30.0, 0.0, 0.0], times: [0.5, 1.0, 3.0, 3.5]}
  - {force: [0.0, -30.0, 0.0], times: [4.5, 5.0, 7.0, 7.5]}
  - {force: [0.0, 0.0, 30.0], times: [8.5, 9.0, 11.0, 11.5]}
duration: 13.0
handle: [0.0, 0.0, 0.1]      # [m] handle point in the tool frame
controller: {K: [600, 600, 600, 60, 60, 60], D: [120, 120, 120, 12, 12, 12], K_P: 0.2, dt: 0.01,
             integration: accumulating, gamma: 100.0}
servo: {bandwidth_hz: 15.0, damping_ratio: 1.0, substeps: 8, latency_cycles: 1}
force_noise: 0.5             # [N] unfiltered, noisy sensor
torque_noise: 0.05
smoke: false                 # true: 1.5 s
hydra:
  run:
    dir: outputs/exp_fig5_19/${now:%Y-%m-%d_%H-%M-%S}
