<?xml version="1.0"?>
<!-- Probe: <inertial> frames rotated from their link frames (rpy), full inertia tensors.
     A parser that ignores the inertial rpy moves M and tau. -->
<robot name="probe_rotated_inertial">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0.05 0.02 0.25" rpy="0.3 -0.5 0.7"/><mass value="3.0"/>
      <inertia ixx="0.09" iyy="0.05" izz="0.07" ixy="0.004" ixz="-0.006" iyz="0.002"/></inertial>
  </link>
  <link name="l2">
    <inertial><origin xyz="0.2 0.0 0.03" rpy="1.2 0.4 -0.9"/><mass value="2.0"/>
      <inertia ixx="0.02" iyy="0.06" izz="0.05" ixy="0.0" ixz="0.003" iyz="-0.001"/></inertial>
  </link>
  <link name="l3">
    <inertial><origin xyz="0.0 0.1 0.0" rpy="-0.7 0.0 2.1"/><mass value="1.0"/>
      <inertia ixx="0.01" iyy="0.012" izz="0.015" ixy="0.001" ixz="0.0" iyz="0.0"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.5" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0" rpy="0 0.3 0"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
</robot>
