# Any two CAD meshes by path (STL/OBJ/PLY). The default: the shipped keyed shaft into its hub.
name: mesh_pair
kwargs:
  passive_mesh: assets:keyed_hub.stl
  active_mesh: assets:keyed_shaft.stl
  goal_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
  grasp_point: [0.0, 0.0, 0.0]
  scale: 1.0
  spacing: 0.001
  grid_resolution: 4.0e-4
strategy_axis: [0.0, 0.0, -1.0]
aim_point: [0.0, 0.0, -0.012]   # m in A: the point a person lines up (the tip)
