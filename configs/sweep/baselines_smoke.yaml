# @package _global_
# Smoke size of sweep/baselines (CI): python scripts/eval_skill.py --config-name sweep/baselines_smoke dataset=...
defaults:
  - baselines
  - size: smoke
  - _self_
