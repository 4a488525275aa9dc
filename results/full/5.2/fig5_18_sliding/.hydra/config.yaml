seed: 0
robot: ur10
q0:
- 0.0
- -1.2
- 1.6
- -1.97
- -1.5708
- 0.0
rate_hz: 125.0
duration: 14.0
contact_gap: 0.01
force_on: 1.0
target_force: 20.0
target_height: 0.02
slide_start: 6.0
slide_distance: 0.25
controller:
  K:
  - 500
  - 500
  - 50
  - 50
  - 50
  - 50
  D:
  - 0
  - 0
  - 0
  - 0
  - 0
  - 0
  K_P: 0.05
  dt: 0.01
  integration: instantaneous
  gamma: 100.0
surface:
  stiffness: 200000.0
  series_stiffness: 50000.0
  damping: 50.0
  mu_static: 0.35
  mu_kinetic: 0.25
  stribeck_velocity: 0.005
  stick_damping: 20000.0
  slip_velocity: 0.0001
servo:
  bandwidth_hz: 20.0
  damping_ratio: 1.0
  substeps: 8
  latency_cycles: 1
force_noise: 0.2
torque_noise: 0.01
smoke: false
