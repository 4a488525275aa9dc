hydra:
  run:
    dir: outputs/eval_skill/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: /work/main/outputs/reproduce/full/5.1/sweep_k_units_hasty
    subdir: seed_${seed}/k_units_${skill.k}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 2
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      skill.k: 4,16,32
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra/launcher=joblib
    - hydra.launcher.n_jobs=2
    - hydra.sweep.dir=/work/main/outputs/reproduce/full/5.1/sweep_k_units_hasty
    - hydra.sweep.subdir=seed_${seed}/k_units_${skill.k}
    task:
    - dataset=/work/main/outputs/reproduce/full/data/demos_toy_brick_hasty.hdf5
    - skill.k=4,16,32
    - threads=1
    - train.iterations=20000
    - train.patience=8
    - eval.rollouts=500
    - eval.batch=500
    - eval.time_limits=[12.0,20.0]
    - eval.record_worlds=0
    - eval.variants=[{name:fixed,starts:fixed,rollouts:30},{name:strength_1,strength:1.0}]
    - reuse_trained=/work/main/outputs/reproduce/full/5.1
    - seed=0,2,3
    - skip_done=true
  job:
    name: eval_skill
    chdir: null
    override_dirname: eval.batch=500,eval.record_worlds=0,eval.rollouts=500,eval.time_limits=[12.0,20.0],eval.variants=[{name:fixed,starts:fixed,rollouts:30},{name:strength_1,strength:1.0}],reuse_trained=/work/main/outputs/reproduce/full/5.1,seed=0,2,3,skill.k=4,16,32,skip_done=true,threads=1,train.iterations=20000,train.patience=8
    id: ???
    num: ???
    config_name: sweep/k_units
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys:
        - dataset
        - size
        - hydra.sweep.dir
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /work/main/configs
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      operator: default
      task: toy_brick
      skill: lstm_mdn
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
dataset: /work/main/outputs/reproduce/full/data/demos_toy_brick_hasty.hdf5
train_mask: train
valid_mask: valid
seed: 0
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
  k: 4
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
