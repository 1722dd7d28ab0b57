<?xml version="1.0"?>
<!-- a 2-joint arm with a parallel gripper whose right finger mimics the left -->
<robot name="gripper_mimic">
  <link name="base"/>
  <link name="link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint1" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="finger_left"><inertial><origin xyz="0 0 0.02"/><mass value="0.05"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/></inertial></link>
  <link name="finger_right"><inertial><origin xyz="0 0 0.02"/><mass value="0.05"/><inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/></inertial></link>
  <joint name="finger_left_joint" type="prismatic"><parent link="link2"/><child link="finger_left"/><origin xyz="0 0.02 0.1"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
  <joint name="finger_right_joint" type="prismatic"><parent link="link2"/><child link="finger_right"/><origin xyz="0 -0.02 0.1"/><axis xyz="-1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/><mimic joint="finger_left_joint" multiplier="1" offset="0"/></joint>
</robot>
