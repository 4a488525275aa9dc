# Any two CAD meshes by path (STL/OBJ/PLY). The default: the shipped keyed shaft into its hub.
name: mesh_pair
kwargs:
  passive_mesh: assets:keyed_hub.stl
  active_mesh: assets:keyed_shaft.stl
  goal_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
  grasp_point: [0.0, 0.0, 0.0]
  scale: 1.0
  spacing: 0.001
  contact_sdf: mesh       # exact BVH queries; "grid" samples a dense SDF every grid_resolution m
  grid_resolution: 4.0e-4
  start:  # the shaft's tip just above the hub, the key roughly aligned (yaw up to 6 deg: it may catch)
    nominal: [0.0, 0.0, 0.014]
    position_range: [0.0005, 0.0005, 0.001]
    tilt_max: 0.03
    yaw_max: 0.1
strategy_axis: [0.0, 0.0, -1.0]
aim_point: [0.0, 0.0, -0.012]   # m in A: the point a person lines up (the tip)
