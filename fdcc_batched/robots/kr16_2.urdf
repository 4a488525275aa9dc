<?xml version="1.0"?>
<!-- KUKA KR16-2, kinematics and limits as published in ros-industrial/kuka_experimental
     (melodic-devel, kuka_kr16_support/urdf/kr16_2_macro.xacro).
     Visual geometry is a simple stand-in; no inertials (the FDCC virtual model sets its own). -->
<robot name="kr16_2">
  <link name="base_link">
    <visual><origin xyz="0 0 0.2" rpy="0 0 0"/><geometry><cylinder radius="0.2" length="0.4"/></geometry></visual>
  </link>
  <link name="link_1">
    <visual><geometry><box size="0.4 0.3 0.3"/></geometry></visual>
  </link>
  <link name="link_2">
    <visual><origin xyz="0.34 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.09" length="0.68"/></geometry></visual>
  </link>
  <link name="link_3">
    <visual><origin xyz="0.335 0 -0.035" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.07" length="0.67"/></geometry></visual>
  </link>
  <link name="link_4"/>
  <link name="link_5">
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <link name="link_6">
    <visual><origin xyz="0.079 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.158"/></geometry></visual>
  </link>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.675" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2288591161895095" upper="3.2288591161895095" velocity="2.722713633111154" effort="0"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.26 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.705260340591211" upper="0.6108652381980153" velocity="2.722713633111154" effort="0"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.68 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2689280275926285" upper="2.6878070480712677" velocity="2.722713633111154" effort="0"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.67 0 -0.035" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" velocity="5.759586531581287" effort="0"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2689280275926285" upper="2.2689280275926285" velocity="5.759586531581287" effort="0"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" velocity="10.733774899765127" effort="0"/>
  </joint>
  <joint name="joint_a6-flange" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0.158 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
