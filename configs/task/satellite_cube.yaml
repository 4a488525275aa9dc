# Section 5.3.1: a 400 mm cube into the middle slot of a rack of five blocks, 4 mm clearance.
name: satellite_cube
kwargs:
  clearance: 4.0e-3
  spacing: 0.02
strategy_axis: [-1.0, 0.0, 0.0]
skill_intensity: 1.0   # the shipped skill's wrench scale (skill controllers' default intensity): trained with
                       # start padding and wrench noise it needs none (docs/skill_controller.md, satellite)
aim_point: [-0.2, 0.0, 0.0]   # m in A: the point a person lines up (the tip)
