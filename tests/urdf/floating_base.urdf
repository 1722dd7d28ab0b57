<?xml version="1.0"?>
<!-- a mobile base on a floating joint, with a 3-joint arm -->
<robot name="floating_base">
  <link name="world_link"/>
  <link name="base"><inertial><origin xyz="0 0 0.15"/><mass value="5.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="root" type="floating"><parent link="world_link"/><child link="base"/><origin xyz="0 0 0.3"/><axis xyz="0 1 0"/></joint>
  <link name="link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link3"><inertial><origin xyz="0 0 0.15"/><mass value="1.1547"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0 0 0.2158"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
</robot>
