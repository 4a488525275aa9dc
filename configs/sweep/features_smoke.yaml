# @package _global_
# Smoke size of sweep/features (CI): python scripts/eval_skill.py --config-name sweep/features_smoke dataset=...
defaults:
  - features
  - size: smoke
  - _self_
