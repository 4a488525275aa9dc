# @package _global_
# Baseline: memoryless MDN (N = 0), one tanh layer on the current step only.
defaults:
  - lstm_mdn@skill
  - _self_
skill:
  cell: mlp
train:
  memory: 0
