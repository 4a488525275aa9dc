seed: 0
robot: lwa4p
q0:
- 0.0
- 0.5
- 1.2
- 0.0
- 0.8
- 0.0
rate_hz: 100.0
duration: 9.0
pull:
- 20.0
- 0.0
- 0.0
pull_times:
- 0.5
- 1.5
- 8.0
- 9.0
mappings:
- fd
- ji
- dls
controller:
  K_P: 1.0
  dt: 0.01
  D:
  - 60
  - 60
  - 60
  - 3
  - 3
  - 3
  integration: accumulating
  gamma: 100.0
  dls_alpha: 0.1
force_noise: 0.1
smoke: false
