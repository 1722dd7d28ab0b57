<?xml version="1.0"?>
<!-- a middle link without <inertial>: the links after it still give M(q) full rank -->
<robot name="link_without_inertial">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <link name="adapter"/>
  <link name="l2"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="adapter"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <joint name="j3" type="revolute"><parent link="adapter"/><child link="l2"/><origin xyz="0 0 0.05"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
</robot>
