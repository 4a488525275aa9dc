# @package _global_
# Beyond the thesis (docs/imitation_fidelity.md, section 6): the demos' starts padded with rest rows
# (skill.start_padding, network steps) so their first N·stride steps become labels, together with noise 2.0 on
# the fed-back wrench; judged at strength 1.0 against the teachers on the same starts. Screened on seed-1 starts
# (300 rollouts, 1000 hasty demos, 10 000 iterations, 5 training seeds): padding 0 / 25 gave 55.9 / 79.7 % within
# 12 s, the teachers 73.0 %.
defaults:
  - base
  - _self_
sweep_name: start_padding
train:
  wrench_input_noise: 2.0
hydra:
  sweeper:
    params:
      skill.start_padding: 0,25
