# The thesis' toy assembly (Fig. 3.1/3.2/3.7): tongue under a lip, tilted multi-axis insertion.
name: toy_brick
kwargs:
  clearance: 2.0e-4
  spacing: 0.0015
strategy_axis: null
aim_point: [-0.018, 0.0, -0.003]   # m in A: the point a person lines up (the tip)
skill_intensity: 1.0   # the shipped skill's wrench scale (skill controllers' default intensity): trained with
                       # start padding and wrench noise it needs none (docs/imitation_fidelity.md, section 6)
