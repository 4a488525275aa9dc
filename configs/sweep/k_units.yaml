# @package _global_
# Beyond the thesis: Fig. 5.4's k sweep with the LSTM held at the units the 15·10³-parameter budget gives k = 4
# (45), where the budget shrinks it as the head grows (32 units at k = 16, 22 at k = 32). Does the budget, not the
# mixture, make the larger k worse? k = 4 is the k sweep's own model (copied, reuse_trained). Judged against the
# k sweep in reproduction/findings.py.
defaults:
  - base
  - _self_
sweep_name: k_units
skill:
  units_of_k: 4
train:
  memory: 25
hydra:
  sweeper:
    params:
      skill.k: 4,16,32
