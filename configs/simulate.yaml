# python scripts/simulate.py [task=toy_brick] [num_worlds=64] [strategy=push]
defaults:
  - task: peg_in_hole
  - sim: default
  - _self_
verbose: false         # true: Warp's banner, module loads and driver warnings (errors always show)
seed: 0
num_worlds: 16
duration_s: 8.0
strategy: push_wiggle   # push | push_wiggle
push_force: 20.0        # N
aim_stiffness: 2.0e4    # N/m, centring across the insertion axis
wiggle_torque: 1.0      # N m
wiggle_hz: 2.0
record_worlds: 16       # worlds written to the Rerun file
hydra:
  run:
    dir: outputs/simulate/${task.name}/${now:%Y-%m-%d_%H-%M-%S}
