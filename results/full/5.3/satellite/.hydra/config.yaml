task:
  name: satellite_cube
  kwargs:
    clearance: 0.004
    spacing: 0.02
    start:
      nominal:
      - 0.5
      - 0.0
      - 0.0
      position_range:
      - 0.05
      - 0.05
      - 0.05
      tilt_max: 0.17453292519943295
      yaw_max: 0.17453292519943295
  strategy_axis:
  - -1.0
  - 0.0
  - 0.0
  skill_intensity: 1.0
  aim_point:
  - -0.2
  - 0.0
  - 0.0
cell:
  robot: ur10e
  rate_hz: null
  T_B_O:
  - 1.3
  - 0.0
  - 0.3
  - 0.0
  - 0.0
  - 3.141592653589793
  T_E_A:
  - 0.0
  - 0.0
  - 0.22
  - 0.0
  - 1.5707963267948966
  - 0.0
  T_E_S: null
  q_seed:
  - -0.3852
  - -1.5759
  - 2.2881
  - -0.7123
  - 1.1856
  - 1.5708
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
    c_lin: 2000.0
    c_rot: 50.0
    max_stretch: 0.02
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
