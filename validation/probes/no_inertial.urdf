<?xml version="1.0"?>
<!-- Probe: what PyBullet reads differently about inertials. The root's inertial is rotated and has
     products of inertia (PyBullet's inverse dynamics of a fixed base reads a rotated base inertial
     frame as a rotated world); the moving links have products of inertia (PyBullet diagonalises them
     with an iterative method); the tool has no <inertial> at all, 0.25 m from the last joint (PyBullet
     reads it as 1 kg with unit inertia, URDF as no mass). Normalised, every engine agrees. -->
<robot name="no_inertial">
  <link name="base">
    <inertial><origin xyz="0.01 0.02 0.03" rpy="0.3 -0.2 0.5"/><mass value="2.0"/>
      <inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0.001" ixz="-0.002" iyz="0.003"/></inertial>
  </link>
  <link name="upper">
    <inertial><origin xyz="0.15 0.01 0.0" rpy="0.1 0.2 -0.3"/><mass value="1.2"/>
      <inertia ixx="0.004" iyy="0.012" izz="0.013" ixy="0.0004" ixz="0.0002" iyz="-0.0003"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <link name="fore">
    <inertial><origin xyz="0.1 0 0.01"/><mass value="0.7"/>
      <inertia ixx="0.002" iyy="0.006" izz="0.0065" ixy="0.0001" ixz="0" iyz="0.0002"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0" rpy="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed">
    <parent link="fore"/><child link="tool"/><origin xyz="0.25 0 0"/>
  </joint>
</robot>
