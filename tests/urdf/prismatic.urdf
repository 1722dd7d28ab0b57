<?xml version="1.0"?>
<!-- a 2-joint arm on a linear rail (prismatic joint, m) -->
<robot name="prismatic">
  <link name="base"/>
  <link name="carriage"><inertial><origin xyz="0 0 0.15"/><mass value="3.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="rail" type="prismatic"><parent link="base"/><child link="carriage"/><origin xyz="0 0 0.1"/><axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="200" velocity="1"/></joint>
  <link name="link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="carriage"/><child link="link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
</robot>
