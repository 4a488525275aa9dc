# Section 5.3.1's evaluation: the satellite cube from starts offset by up to 5 cm and 10 deg ("goal
# uncertainty") around a nominal pre-insertion pose 100 mm before the slot's mouth (cube centre at
# x = 0.5 m; front face at 0.3 m, the mouth at 0.2 m), so the sampler rejects almost no draw (2.5e-4 of
# them touch the rack). Position: uniform in a +-5 cm box per axis; orientation: a tilt <= 10 deg about a
# random horizontal (x-y) axis composed with a yaw about z <= 10 deg (up to ~14 deg in all).
# Used to record the demos (docs/demonstrators.md) and by eval_skill.py task=satellite_cube_uncertain.
name: satellite_cube
kwargs:
  clearance: 4.0e-3
  spacing: 0.02
  start:
    nominal: [0.5, 0.0, 0.0]
    position_range: [0.05, 0.05, 0.05]
    tilt_max: 0.17453292519943295   # 10 deg
    yaw_max: 0.17453292519943295    # 10 deg
strategy_axis: [-1.0, 0.0, 0.0]
skill_intensity: 1.0   # the shipped skill's wrench scale (skill controllers' default intensity): trained with
                       # start padding and wrench noise it needs none (docs/skill_controller.md, satellite)
aim_point: [-0.2, 0.0, 0.0]   # m in A: the point a person lines up (the tip)
