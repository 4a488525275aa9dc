# UR10e cell of the satellite module (section 5.3.1): the rack's slot opens towards the robot (-x of O
# points away from it), the 400 mm cube is held at the centre of its +x face (the flange 20 mm off it);
# goal 1.3 m in front of the base, 0.3 m up: the flange travels from 0.58 m to 1.08 m, elbow 2.3 -> 1.2 rad.
robot: ur10e
rate_hz: null
T_B_O: [1.3, 0.0, 0.3, 0.0, 0.0, 3.141592653589793]
T_E_A: [0.0, 0.0, 0.22, 0.0, 1.5707963267948966, 0.0]   # tool axis z_E along -x of O
T_E_S: null
q_seed: [-0.3852, -1.5759, 2.2881, -0.7123, 1.1856, 1.5708]   # IK of the nominal start (A 0.5 m before the goal)
substeps: 1
held_damping: [0.1, 1.0e-4]
servo: {bandwidth_hz: 20.0, damping_ratio: 1.0, substeps: 2, latency_cycles: 1}
# the 10 kg, 0.27 kg m^2 cube on the same structure: dampers near critical for its mass (zeta ~ 1.4 and 1.1)
coupling: {k_lin: 5.0e4, k_rot: 2.0e3, c_lin: 2000.0, c_rot: 50.0, max_stretch: 0.02, max_angle: 0.2}
sensor: {force_noise: 0.2, torque_noise: 0.005, force_bias: [0, 0, 0], torque_bias: [0, 0, 0], cutoff_hz: 200.0}
