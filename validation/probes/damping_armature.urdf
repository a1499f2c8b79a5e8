<?xml version="1.0"?>
<!-- Probe: joint damping and friction, and Drake's rotor inertia and gear ratio on a
     transmission. Normalised away by default; with keep_joint_dynamics MuJoCo's tau
     carries the damping and Drake's M the reflected rotor inertia. -->
<robot name="probe_damping_armature" xmlns:drake="http://drake.mit.edu">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="2.0"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0 0"/><mass value="1.5"/>
    <inertia ixx="0.005" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/><dynamics damping="0.8" friction="0.2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4" rpy="1.5708 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/><dynamics damping="0.3"/></joint>
  <transmission name="t2">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m2"><drake:rotor_inertia value="0.0002"/><drake:gear_ratio value="50"/></actuator>
  </transmission>
</robot>
