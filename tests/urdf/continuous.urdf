<?xml version="1.0"?>
<!-- a continuous (unlimited, wrapping) joint at the wrist -->
<robot name="continuous">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="turret"><inertial><origin xyz="0 0 0.15"/><mass value="0.8"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="link2"/><child link="turret"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/></joint>
</robot>
