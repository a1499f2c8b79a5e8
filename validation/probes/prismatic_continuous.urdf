<?xml version="1.0"?>
<!-- Probe: a prismatic joint and a continuous joint (Pinocchio stores a continuous joint
     as (cos, sin): joints must be mapped by name and angle, not by index). -->
<robot name="probe_prismatic_continuous">
  <link name="base"/>
  <link name="carriage"><inertial><origin xyz="0 0 0.05"/><mass value="4.0"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="wheel"><inertial><origin xyz="0.1 0.02 0"/><mass value="1.2"/>
    <inertia ixx="0.004" iyy="0.006" izz="0.004" ixy="0.0005" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.15 0 0"/><mass value="0.8"/>
    <inertia ixx="0.001" iyy="0.006" izz="0.006" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="carriage"/><origin rpy="0 1.0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.8" effort="100" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="carriage"/><child link="wheel"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit effort="10" velocity="10"/></joint>
  <joint name="elbow" type="revolute"><parent link="wheel"/><child link="arm"/><origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
</robot>
