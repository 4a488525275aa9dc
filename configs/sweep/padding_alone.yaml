# @package _global_
# Beyond the thesis: the demos' starts padded (skill.start_padding) *without* the noise on the fed-back wrench,
# the fourth cell of the 2 x 2 {padding 0, 25} x {noise 0, 2} with the wrench_noise sweep (padding 0) and the
# start_padding sweep (noise 2): does either lever work alone? Judged at strength 1.0 (reproduction/findings.py).
defaults:
  - base
  - _self_
sweep_name: padding_alone
train:
  wrench_input_noise: 0.0
hydra:
  sweeper:
    params:
      skill.start_padding: 25
