<?xml version="1.0"?>
<!-- A planar four-bar: crank and coupler on one branch, rocker on the other,
     closed by a spherical loop joint at the coupler tip. Ground link 0.3 m,
     crank 0.1 m, coupler 0.3 m, rocker 0.25 m. -->
<robot name="four_bar">
  <link name="ground"/>
  <link name="crank">
    <inertial><origin xyz="0.05 0 0"/><mass value="1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <link name="coupler">
    <inertial><origin xyz="0.15 0 0"/><mass value="2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1.5e-2" iyz="0" izz="1.5e-2"/></inertial>
  </link>
  <link name="coupler_tip"/>
  <link name="rocker">
    <inertial><origin xyz="0.125 0 0"/><mass value="1.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="8e-3" iyz="0" izz="8e-3"/></inertial>
  </link>
  <joint name="crank_joint" type="revolute">
    <parent link="ground"/><child link="crank"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="10" velocity="10"/>
  </joint>
  <joint name="coupler_joint" type="revolute">
    <parent link="crank"/><child link="coupler"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="10" velocity="10"/>
  </joint>
  <joint name="coupler_tip_joint" type="fixed">
    <parent link="coupler"/><child link="coupler_tip"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="rocker_joint" type="revolute">
    <parent link="ground"/><child link="rocker"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="10" velocity="10"/>
  </joint>
  <loop_joint name="tip" type="spherical">
    <link1 link="coupler_tip" xyz="0 0 0" rpy="0 0 0"/>
    <link2 link="rocker" xyz="0.25 0 0" rpy="0 0 0"/>
  </loop_joint>
</robot>
