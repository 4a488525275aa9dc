<?xml version="1.0"?>
<!-- Universal Robots UR10e: the UR10 URDF's frame layout (ros-industrial/universal_robot ur_macro.xacro) with
     the UR10e's nominal DH parameters as published by Universal Robots ("DH parameters for calculations of
     kinematics and dynamics", universal-robots.com/articles/ur/application-installation/) and in
     ur_description/config/ur10e/default_kinematics.yaml (Universal_Robots_ROS2_Description):
     d1 = 0.1807, a2 = -0.6127, a3 = -0.57155, d4 = 0.17415, d5 = 0.11985, d6 = 0.11655 m; alpha = (pi/2, 0, 0,
     pi/2, -pi/2, 0). Joint limits from ur10e joint_limits.yaml: base/shoulder 120 deg/s and 330 Nm, elbow
     180 deg/s and 150 Nm, wrists 180 deg/s and 56 Nm. Nominal kinematics (no per-robot calibration).
     Visual geometry is a simple stand-in; no inertials (the FDCC virtual model sets its own). -->
<robot name="ur10e">
  <link name="base_link"/>
  <link name="base_link_inertia">
    <visual><geometry><cylinder radius="0.075" length="0.04"/></geometry></visual>
  </link>
  <link name="shoulder_link">
    <visual><geometry><cylinder radius="0.075" length="0.15"/></geometry></visual>
  </link>
  <link name="upper_arm_link">
    <visual><origin xyz="-0.30635 0 0.176" rpy="0 1.570796327 0"/><geometry><cylinder radius="0.06" length="0.6127"/></geometry></visual>
  </link>
  <link name="forearm_link">
    <visual><origin xyz="-0.285775 0 0.04" rpy="0 1.570796327 0"/><geometry><cylinder radius="0.045" length="0.57155"/></geometry></visual>
  </link>
  <link name="wrist_1_link">
    <visual><geometry><cylinder radius="0.045" length="0.12"/></geometry></visual>
  </link>
  <link name="wrist_2_link">
    <visual><geometry><cylinder radius="0.045" length="0.12"/></geometry></visual>
  </link>
  <link name="wrist_3_link">
    <visual><geometry><cylinder radius="0.045" length="0.04"/></geometry></visual>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/><child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1807" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0943951023931953" effort="330.0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0943951023931953" effort="330.0"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.6127 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="150.0"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.57155 0 0.17415" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56.0"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 -0.11985 0" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56.0"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0.11655 0" rpy="1.570796326589793 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56.0"/>
  </joint>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
</robot>
