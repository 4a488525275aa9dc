# @package _global_
# Fig. 5.4: mixture components k at (nearly) equal parameter count, N = 25. The thesis' exceptions
# (k = 1: 50e3, k = 2: 30e3 parameters) are skill.budget_exceptions; set it to {} for a strict budget.
defaults:
  - base
  - _self_
sweep_name: k
train:
  memory: 25
hydra:
  sweeper:
    params:
      skill.k: 1,2,4,8,16,32
