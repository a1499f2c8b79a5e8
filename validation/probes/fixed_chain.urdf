<?xml version="1.0"?>
<!-- Probe: a chain of fixed joints with massive links between two revolute joints, and a
     fixed tool at the tip. MuJoCo fuses such bodies by default (fusestatic). -->
<robot name="probe_fixed_chain">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="2.0"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="f1"><inertial><origin xyz="0.05 0 0"/><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="f2"/>
  <link name="f3"><inertial><origin xyz="0 0.03 0.01" rpy="0.2 0.1 0"/><mass value="0.7"/>
    <inertia ixx="0.002" iyy="0.001" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>
    <inertia ixx="0.005" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0 0 0.02"/><mass value="0.3"/>
    <inertia ixx="0.0002" iyy="0.0002" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/></joint>
  <joint name="fix1" type="fixed"><parent link="l1"/><child link="f1"/><origin xyz="0 0 0.4" rpy="0 0 0.5"/></joint>
  <joint name="fix2" type="fixed"><parent link="f1"/><child link="f2"/><origin xyz="0.1 0 0" rpy="1.5708 0 0"/></joint>
  <joint name="fix3" type="fixed"><parent link="f2"/><child link="f3"/><origin xyz="0 0.05 0" rpy="0 -0.4 0"/></joint>
  <joint name="j2" type="revolute"><parent link="f3"/><child link="l2"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="fix_tool" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.3 0 0" rpy="0 1.5708 0"/></joint>
</robot>
