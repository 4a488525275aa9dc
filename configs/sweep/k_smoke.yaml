# @package _global_
# Smoke size of sweep/k (CI): python scripts/eval_skill.py --config-name sweep/k_smoke dataset=...
defaults:
  - k
  - size: smoke
  - _self_
