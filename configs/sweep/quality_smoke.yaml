# @package _global_
# Smoke size of sweep/quality (CI): python scripts/eval_skill.py --config-name sweep/quality_smoke dataset=...
defaults:
  - quality
  - size: smoke
  - _self_
