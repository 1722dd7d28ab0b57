<?xml version="1.0"?>
<!-- a torso with two 3-joint arms: a tree, not a chain -->
<robot name="two_arm_tree">
  <link name="torso"/>
  <link name="left_link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="left_joint1" type="revolute"><parent link="torso"/><child link="left_link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="left_link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="left_joint2" type="revolute"><parent link="left_link1"/><child link="left_link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="left_link3"><inertial><origin xyz="0 0 0.15"/><mass value="1.1547"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="left_joint3" type="revolute"><parent link="left_link2"/><child link="left_link3"/><origin xyz="0 0 0.2158"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="right_link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="right_joint1" type="revolute"><parent link="torso"/><child link="right_link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="right_link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="right_joint2" type="revolute"><parent link="right_link1"/><child link="right_link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="right_link3"><inertial><origin xyz="0 0 0.15"/><mass value="1.1547"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="right_joint3" type="revolute"><parent link="right_link2"/><child link="right_link3"/><origin xyz="0 0 0.2158"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
</robot>
