dataset: /work/main/outputs/reproduce/full/data/demos_toy_brick_hasty.hdf5
train_mask: train
valid_mask: valid
seed: 2
threads: 1
device: cpu
resume: true
reuse_trained: /work/main/outputs/reproduce/full/5.1
progress: false
train:
  memory: 25
  iterations: 20000
  batch_size: 128
  lr: 0.0005
  grad_clip: 1.0
  eval_interval: 250
  checkpoint_interval: 1000
  eval_samples: 4096
  patience: 8
  min_delta: 0.001
  wrench_input_noise: 0.0
skill:
  cell: lstm
  head: mdn
  k: 32
  units: null
  units_of_k: 4
  param_budget: 15000
  budget_exceptions:
    1: 50000
    2: 30000
  features: x,x_dot,f_h
  dropout: 0.1
  sigma_floor: 0.001
  stride: 10
  start_padding: 0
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
operator:
  force_level:
  - 0.22
  - 0.5
  torque_level:
  - 0.35
  - 0.8
  response_time:
  - 0.2
  - 0.45
  rot_response_time:
  - 0.25
  - 0.6
  latency_s:
  - 0.04
  - 0.13
  anticipation:
  - 0.2
  - 0.9
  noise:
  - 0.02
  - 0.08
  noise_time:
  - 0.1
  - 0.4
  wiggle_freq:
  - 0.7
  - 2.5
  wiggle_amp:
  - 0.4
  - 1.0
  wiggle_time:
  - 1.0
  - 3.0
  tilt_time:
  - 0.8
  - 2.0
  press_time:
  - 0.8
  - 2.0
  press_force:
  - 0.2
  - 0.5
  pause_time:
  - 0.3
  - 1.5
  hesitation:
  - 0.2
  - 0.7
  stall_window:
  - 0.6
  - 1.6
  cross_coupling:
  - -0.12
  - 0.12
  strategy_concentration: 0.7
  backoff_weight: 0.3
  learning_trials:
  - 5.0
  - 40.0
  learning_gain: 0.6
checkpoint: null
policy: skill
teachers:
  seed: 0
  num_operators: 12
  session_trials: 1026
  experience_from: null
train_first: true
skip_done: true
eval:
  starts: mixed
  rollouts: 500
  batch: 500
  time_limits:
  - 12.0
  - 20.0
  mode: sample
  hold: null
  window: null
  strength: 2.0
  noise_scale: 0.5
  record_worlds: 0
  curves: false
  clip_wrench: true
  variants:
  - name: fixed
    starts: fixed
    rollouts: 30
  - name: strength_1
    strength: 1.0
sweep_name: k_units
