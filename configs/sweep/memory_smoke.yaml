# @package _global_
# Smoke size of sweep/memory (CI): python scripts/eval_skill.py --config-name sweep/memory_smoke dataset=...
defaults:
  - memory
  - size: smoke
  - _self_
