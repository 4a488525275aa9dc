seed: 0
robot: ur10
q0:
- 0.0
- -1.2
- 1.6
- -1.97
- -1.5708
- 0.0
rates_hz:
- 83.3
- 100.0
- 125.0
- 500.0
stiffness_range:
- 1000.0
- 1000000.0
n_stiffness: 40
gain_range:
- 0.001
- 10.0
n_gains: 50
duration: 4.0
target_force: 10.0
start_gap: 0.0005
dt: 0.01
servo:
  bandwidth_hz: 20.0
  damping_ratio: 1.0
  substeps: 4
  latency_cycles: 1
force_noise: 0.1
settle_tol: 1.0
settle_window: 0.5
smoke: false
