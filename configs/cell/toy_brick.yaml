# UR10e cell of the toy assembly (section 5.3.2): the passive brick on the table in front of the robot,
# the active brick held below the flange (tool pointing down), a slightly off-centre, rotated grasp.
robot: ur10e
rate_hz: null                  # null: the robot's interface rate (UR10e 500 Hz, UR10 125 Hz)
T_B_O: [0.55, 0.15, 0.25, 0.0, 0.0, 0.3]        # [x, y, z] m, rotation vector rad
T_E_A: [0.01, -0.005, 0.10, 3.141592653589793, 0.0, 0.0]
T_E_S: null                    # sensor at the flange
q_seed: [0.3, -1.9, 2.1, -1.77, -1.5708, 0.0]   # rad, elbow up, tool down: IK starts here
substeps: 1
held_damping: [0.1, 1.0e-4]    # N s/m, N m s/rad: air and gripper losses
servo: {bandwidth_hz: 20.0, damping_ratio: 1.0, substeps: 2, latency_cycles: 1}
# robot structure + wrist F/T sensor + gripper in series (docs/skill_controller.md: why these values)
coupling: {k_lin: 5.0e4, k_rot: 2.0e3, c_lin: 200.0, c_rot: 2.0, max_stretch: 0.01, max_angle: 0.2}
sensor: {force_noise: 0.2, torque_noise: 0.005, force_bias: [0, 0, 0], torque_bias: [0, 0, 0], cutoff_hz: 200.0}
