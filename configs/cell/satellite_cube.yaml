# UR10e cell of the satellite module (section 5.3.1): the rack's slot opens towards the robot (-x of O
# points away from it), the 400 mm cube is held at the centre of its +x face (the flange 20 mm off it).
robot: ur10e
rate_hz: null
T_B_O: [1.05, 0.0, 0.35, 0.0, 0.0, 3.141592653589793]
T_E_A: [0.0, 0.0, 0.22, 0.0, -1.5707963267948966, 0.0]
T_E_S: null
q_seed: [0.0, -1.3, 1.6, -0.3, 1.5708, 0.0]
substeps: 1
held_damping: [0.1, 1.0e-4]
servo: {bandwidth_hz: 20.0, damping_ratio: 1.0, substeps: 2, latency_cycles: 1}
coupling: {k_lin: 5.0e4, k_rot: 2.0e3, c_lin: 200.0, c_rot: 2.0, max_stretch: 0.02, max_angle: 0.2}
sensor: {force_noise: 0.2, torque_noise: 0.005, force_bias: [0, 0, 0], torque_bias: [0, 0, 0], cutoff_hz: 200.0}
