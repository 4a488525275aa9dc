task:
  name: toy_brick
  kwargs:
    clearance: 0.0002
    spacing: 0.0015
  strategy_axis: null
  aim_point:
  - -0.018
  - 0.0
  - -0.003
  skill_intensity: 1.0
cell:
  robot: ur10e
  rate_hz: null
  T_B_O:
  - 0.55
  - 0.15
  - 0.25
  - 0.0
  - 0.0
  - 0.3
  T_E_A:
  - 0.01
  - -0.005
  - 0.1
  - 3.141592653589793
  - 0.0
  - 0.0
  T_E_S: null
  q_seed:
  - 0.3
  - -1.9
  - 2.1
  - -1.77
  - -1.5708
  - 0.0
  substeps: 1
  held_damping:
  - 0.1
  - 0.0001
  servo:
    bandwidth_hz: 20.0
    damping_ratio: 1.0
    substeps: 2
    latency_cycles: 1
  coupling:
    k_lin: 50000.0
    k_rot: 2000.0
    c_lin: 200.0
    c_rot: 2.0
    max_stretch: 0.01
    max_angle: 0.2
  sensor:
    force_noise: 0.2
    torque_noise: 0.005
    force_bias:
    - 0
    - 0
    - 0
    torque_bias:
    - 0
    - 0
    - 0
    cutoff_hz: 200.0
checkpoint: null
robot: null
trials: 1000
batch: 1000
time_limit: 60.0
free_part: true
seed: 0
threads: 1
device: cpu
progress: false
record_worlds: 16
controller:
  skill_rate_hz: null
  intensity: ${oc.select:task.skill_intensity,1.0}
  time_scale: 1.0
  response_time: 0.005
  gamma: 100.0
  mode: sample
  noise_scale: 0.5
  clip_wrench: true
  belief_position_error: 0.0002
  belief_angle_error: 0.001745
