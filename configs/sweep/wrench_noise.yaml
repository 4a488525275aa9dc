# @package _global_
# Beyond the thesis (docs/imitation_fidelity.md): noise on the fed-back wrench input during training, so the
# skill cannot lean on f_h[t+s] ≈ f_h[t]; judged at strength 1.0 against its teachers on the same starts.
# The levels were screened on seed-1 starts (300 rollouts): 0 / 0.5 / 1 / 2 gave 45 / 45 / 58 / 67 % within 12 s.
defaults:
  - base
  - _self_
sweep_name: wrench_noise
hydra:
  sweeper:
    params:
      train.wrench_input_noise: 0.0,1.0,2.0
