<?xml version="1.0"?>
<!-- Schunk LWA4P (Powerball), kinematics and limits as published in ipa320/schunk_modular_robotics
     (kinetic_dev, schunk_description/urdf/lwa4p/lwa4p.urdf.xacro; pi rounded as in the source,
     limits include the xacro's 0.02 rad safety offset). The source has no flange offset; the fixed
     tool0 frame added here coincides with arm_6_link so that every shipped robot names its tool tool0.
     Visual geometry is a simple stand-in; no inertials (the FDCC virtual model sets its own). -->
<robot name="lwa4p">
  <link name="arm_base_link">
    <visual><geometry><cylinder radius="0.07" length="0.1"/></geometry></visual>
  </link>
  <link name="arm_1_link">
    <visual><geometry><sphere radius="0.07"/></geometry></visual>
  </link>
  <link name="arm_2_link">
    <visual><origin xyz="0 0.175 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.35"/></geometry></visual>
  </link>
  <link name="arm_3_link">
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <link name="arm_4_link">
    <visual><origin xyz="0 0 0.1525" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.305"/></geometry></visual>
  </link>
  <link name="arm_5_link">
    <visual><geometry><sphere radius="0.05"/></geometry></visual>
  </link>
  <link name="arm_6_link">
    <visual><geometry><cylinder radius="0.04" length="0.02"/></geometry></visual>
  </link>
  <link name="tool0"/>

  <joint name="arm_1_joint" type="revolute">
    <parent link="arm_base_link"/><child link="arm_1_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" velocity="1.26" effort="370"/>
  </joint>
  <joint name="arm_2_joint" type="revolute">
    <parent link="arm_1_link"/><child link="arm_2_link"/>
    <origin xyz="0 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" velocity="1.26" effort="370"/>
  </joint>
  <joint name="arm_3_joint" type="revolute">
    <parent link="arm_2_link"/><child link="arm_3_link"/>
    <origin xyz="0 0.350 0" rpy="0 3.14159 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.694" upper="2.694" velocity="1.26" effort="176"/>
  </joint>
  <joint name="arm_4_joint" type="revolute">
    <parent link="arm_3_link"/><child link="arm_4_link"/>
    <origin xyz="0 0 0" rpy="-1.5708 3.14159 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" velocity="1.26" effort="176"/>
  </joint>
  <joint name="arm_5_joint" type="revolute">
    <parent link="arm_4_link"/><child link="arm_5_link"/>
    <origin xyz="0 0.005263 0.305" rpy="1.5708 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" velocity="1.26" effort="41.6"/>
  </joint>
  <joint name="arm_6_joint" type="revolute">
    <parent link="arm_5_link"/><child link="arm_6_link"/>
    <origin xyz="0 0 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" velocity="1.26" effort="20.1"/>
  </joint>
  <joint name="arm_6-tool0" type="fixed">
    <parent link="arm_6_link"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
