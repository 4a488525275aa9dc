# Impatient, forceful operators: short stalls, few pauses, strong pushes (quick but rough demonstrations).
defaults:
  - default
  - _self_
force_level: [0.5, 0.9]
response_time: [0.12, 0.25]
hesitation: [0.0, 0.2]
pause_time: [0.1, 0.4]
stall_window: [0.3, 0.8]
