<?xml version="1.0"?>
<!-- visual and collision meshes that do not exist (dynamics never need them) -->
<robot name="missing_meshes">
  <link name="base"><visual><geometry><mesh filename="package://nowhere/base.stl"/></geometry></visual></link>
  <link name="l1"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial><visual><geometry><mesh filename="meshes/l1.dae"/></geometry></visual></link>
  <link name="l2"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial><collision><geometry><mesh filename="/no/such/l2.stl"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0.05 0 0.2"/><axis xyz="0 1 0"/></joint>
</robot>
