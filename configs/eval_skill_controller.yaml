# Skill controllers (thesis sections 3.4, 5.3): a trained skill drives FDCC arms that hold the active part.
#   python scripts/eval_skill_controller.py [CHECKPOINT] [task=satellite_cube] [robot=ur10] [trials=1000]
# The last stdout line is one JSON object {"task", "robot", "trials", "success_rate", "median_time_s",
# "free_part_success_rate", "wall_s", ...}. Default: the shipped toy-brick skill on 16 UR10e arms.
defaults:
  - task: toy_brick
  - cell: ${task}
  - _self_
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)

checkpoint: null       # null: the skill shipped for the task (skill_controller/assets/<task>_skill.pt)
robot: null            # null: the cell's robot; e.g. ur10 (125 Hz), ur10e (500 Hz)
trials: 16             # held-out mixed starts (the task's start sampler, a seed disjoint from training)
batch: 1000            # arms simulated at once
time_limit: 20.0       # s (section 5.3's experiments: 60)
free_part: true        # the same checkpoint on the same starts in the free-part simulator (transfer ratio)
seed: 0                # starts, belief errors, sensor noise and the skill's sampling derive from it
threads: 2
device: cpu            # "cuda:0" where there is one
progress: true
record_worlds: 16      # traced trials: plots and the .rrd

controller:
  skill_rate_hz: null  # null: the rate the skill was trained at (100 Hz / stride); thesis: toy 5, satellite 8
  intensity: ${oc.select:task.skill_intensity,1.0}  # section 5.3.3 scaling of the skill's wrench (scalar or 6
                       # values); default: the shipped skill's own (configs/task/<task>.yaml: 1.0 for the toy
                       # brick and the satellite since both are trained with start padding), else 1.0
  time_scale: 1.0      # section 5.3.3: >= 1 slows the strategy down (ticks and free-space speed)
  response_time: 0.005 # s, FDCC's virtual-dynamics time constant
  gamma: 100.0
  mode: sample
  noise_scale: 0.5
  window: null         # null: the skill's state carried through the trial (the thesis); W: every tick re-encodes
                       # the last W ticks from a zero state; trained: the checkpoint's N + 1 (its training windows)
  clip_wrench: true
  belief_position_error: 2.0e-4   # m, localisation error of T_B_O (max, random direction per trial)
  belief_angle_error: 0.001745    # rad (0.1 deg)

hydra:
  run:
    dir: outputs/eval_skill_controller/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/eval_skill_controller/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
