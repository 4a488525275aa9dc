# Round or square peg into a blind hole; `size` picks an IndustReal pair (8mm / 12mm / 16mm) or null.
name: peg_in_hole
kwargs:
  shape: round
  size: 8mm
  peg_width: 0.008
  clearance: 1.0e-4
  spacing: 0.001
strategy_axis: [0.0, 0.0, -1.0]
aim_point: [0.0, 0.0, -0.015]   # m in A: the point a person lines up (the tip)
