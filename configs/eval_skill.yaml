# Closed-loop evaluation of a trained skill (thesis section 5.1.2): scripts/eval_skill.py CHECKPOINT
# The last stdout line is one JSON object {"task", "rollouts", "success_rate", "median_time_s", "wall_s", ...}.
defaults:
  - task: toy_brick
  - operator: default  # policy=teachers: the operator family (configs/operator/)
  - _self_
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)

checkpoint: ???        # checkpoint.pt from scripts/train_skill.py (a positional path is rewritten to this)
policy: skill          # skill: the checkpoint | teachers: the human-like demonstrators on the same starts
                       # (the imitation-fidelity baseline; no checkpoint, strength and mode do not apply)
teachers:              # policy=teachers: the people of a recording session (as record_demos.yaml)
  seed: 0              # record_demos.py's seed: the same people as that session
  num_operators: 12
  session_trials: 1026 # experience drawn over a session this long (1000 kept demos of the hasty family)
  experience_from: null  # a dataset: each trial's person and experience drawn from its training demos' instead
train_first: false     # sweeps: train into this run folder first (needs the train_skill keys, configs/sweep/)
skip_done: false       # a run folder holding results.json already (an evaluated model): print it, run nothing
                       # (scripts/reproduce.py relaunches a sweep's seed this way, its finished models kept)
seed: 0                # the one seed: held-out starts and the policy's sampling derive from it
threads: 2
device: cpu            # "cuda:0" where there is one
progress: true

eval:
  starts: mixed        # mixed: held-out sampler starts | fixed: the thesis' fixed start of Fig. 5.3
  rollouts: 1000
  batch: 1000          # worlds simulated at once (the policy's num_worlds)
  time_limits: [12.0, 20.0]   # s; success rate and median time are quoted for the longest
  mode: sample         # sample | mean | low_noise (section 3.3.5)
  hold: null           # frames between skill predictions; null: the checkpoint's stride (100 Hz data)
  window: null         # null: the encoder state runs on from the rollout's start (the thesis, section 3.3.2); W: each
                       # prediction re-encodes the last W predictions' rows from a zero state; trained: W = N + 1, the
                       # checkpoint's training windows (skill_model/window_policy.py)
  strength: 2.0        # output scale; the network sees f_h_prev / strength. Toy brick: 2.0 beat 1.0-1.8 and 2.3-2.6
                       # (chosen on seed-1 starts, docs/skill_studies.md); higher slows the 12 s rate
  noise_scale: 0.5
  record_worlds: 16    # rollouts written to rollouts.rrd
  curves: false        # also write distance_curve.csv: every rollout's goal distance every 0.1 s (Fig. 5.3's plateaus)
  clip_wrench: true    # bound |f| and |tau| to the task's teach-device limits (section 3.2.3)
  variants: []         # more evaluations of the same model, e.g. [{name: fixed, starts: fixed, rollouts: 30}, {name: s1, strength: 1.0}]

hydra:
  run:
    dir: outputs/eval_skill/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/eval_skill/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
