# @package _global_
# Fig. 5.6: input feature ablation, k = 4, N = 25 (the MDN/LSTM unchanged, m refit to the budget).
defaults:
  - base
  - _self_
sweep_name: features
skill:
  k: 4
train:
  memory: 25
hydra:
  sweeper:
    params:
      skill.features: x,x_dot,"x,x_dot","x,x_dot,f_h"
