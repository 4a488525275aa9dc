# The satellite cell for the goal-uncertainty starts (same robot placement and grasp).
defaults:
  - satellite_cube
  - _self_
