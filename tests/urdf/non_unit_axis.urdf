<?xml version="1.0"?>
<!-- joint axes that are not unit vectors (0 0 2, 0 3 4) -->
<robot name="non_unit_axis">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/><axis xyz="0 0 2"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 3 4"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.05 0 0.2"/><axis xyz="0 1 0"/></joint>
</robot>
