<?xml version="1.0"?>
<!-- a humanoid's 30 joints without a floating joint: loads as one fixed-base tree -->
<robot name="tree_30_joints">
  <link name="pelvis"/>
  <link name="leg_l_link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_l_joint1" type="revolute"><parent link="pelvis"/><child link="leg_l_link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_l_link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_l_joint2" type="revolute"><parent link="leg_l_link1"/><child link="leg_l_link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_l_link3"><inertial><origin xyz="0 0 0.15"/><mass value="1.1547"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_l_joint3" type="revolute"><parent link="leg_l_link2"/><child link="leg_l_link3"/><origin xyz="0 0 0.2158"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_l_link4"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_l_joint4" type="revolute"><parent link="leg_l_link3"/><child link="leg_l_link4"/><origin xyz="0 0 0.1979"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_l_link5"><inertial><origin xyz="0 0 0.15"/><mass value="0.8944"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_l_joint5" type="revolute"><parent link="leg_l_link4"/><child link="leg_l_link5"/><origin xyz="0 0 0.1851"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_l_link6"><inertial><origin xyz="0 0 0.15"/><mass value="0.8165"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_l_joint6" type="revolute"><parent link="leg_l_link5"/><child link="leg_l_link6"/><origin xyz="0 0 0.1753"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_r_link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_r_joint1" type="revolute"><parent link="pelvis"/><child link="leg_r_link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_r_link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_r_joint2" type="revolute"><parent link="leg_r_link1"/><child link="leg_r_link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_r_link3"><inertial><origin xyz="0 0 0.15"/><mass value="1.1547"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_r_joint3" type="revolute"><parent link="leg_r_link2"/><child link="leg_r_link3"/><origin xyz="0 0 0.2158"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_r_link4"><inertial><origin xyz="0 0 0.15"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_r_joint4" type="revolute"><parent link="leg_r_link3"/><child link="leg_r_link4"/><origin xyz="0 0 0.1979"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_r_link5"><inertial><origin xyz="0 0 0.15"/><mass value="0.8944"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_r_joint5" type="revolute"><parent link="leg_r_link4"/><child link="leg_r_link5"/><origin xyz="0 0 0.1851"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="leg_r_link6"><inertial><origin xyz="0 0 0.15"/><mass value="0.8165"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="leg_r_joint6" type="revolute"><parent link="leg_r_link5"/><child link="leg_r_link6"/><origin xyz="0 0 0.1753"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="torso_link1"><inertial><origin xyz="0 0 0.15"/><mass value="2.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="torso_joint1" type="revolute"><parent link="pelvis"/><child link="torso_link1"/><origin xyz="0 0 0.3000"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="torso_link2"><inertial><origin xyz="0 0 0.15"/><mass value="1.4142"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="torso_joint2" type="revolute"><parent link="torso_link1"/><child link="torso_link2"/><origin xyz="0 0 0.2437"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link1"><inertial><origin xyz="0 0 0.15"/><mass value="1.2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint1" type="revolute"><parent link="torso_link2"/><child link="arm_l_link1"/><origin xyz="0 0 0.1800"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link2"><inertial><origin xyz="0 0 0.15"/><mass value="0.8485"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint2" type="revolute"><parent link="arm_l_link1"/><child link="arm_l_link2"/><origin xyz="0 0 0.1462"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link3"><inertial><origin xyz="0 0 0.15"/><mass value="0.6928"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint3" type="revolute"><parent link="arm_l_link2"/><child link="arm_l_link3"/><origin xyz="0 0 0.1295"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link4"><inertial><origin xyz="0 0 0.15"/><mass value="0.6"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint4" type="revolute"><parent link="arm_l_link3"/><child link="arm_l_link4"/><origin xyz="0 0 0.1188"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link5"><inertial><origin xyz="0 0 0.15"/><mass value="0.5367"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint5" type="revolute"><parent link="arm_l_link4"/><child link="arm_l_link5"/><origin xyz="0 0 0.1111"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link6"><inertial><origin xyz="0 0 0.15"/><mass value="0.4899"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint6" type="revolute"><parent link="arm_l_link5"/><child link="arm_l_link6"/><origin xyz="0 0 0.1052"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_l_link7"><inertial><origin xyz="0 0 0.15"/><mass value="0.4536"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_l_joint7" type="revolute"><parent link="arm_l_link6"/><child link="arm_l_link7"/><origin xyz="0 0 0.1004"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link1"><inertial><origin xyz="0 0 0.15"/><mass value="1.2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint1" type="revolute"><parent link="torso_link2"/><child link="arm_r_link1"/><origin xyz="0 0 0.1800"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link2"><inertial><origin xyz="0 0 0.15"/><mass value="0.8485"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint2" type="revolute"><parent link="arm_r_link1"/><child link="arm_r_link2"/><origin xyz="0 0 0.1462"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link3"><inertial><origin xyz="0 0 0.15"/><mass value="0.6928"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint3" type="revolute"><parent link="arm_r_link2"/><child link="arm_r_link3"/><origin xyz="0 0 0.1295"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link4"><inertial><origin xyz="0 0 0.15"/><mass value="0.6"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint4" type="revolute"><parent link="arm_r_link3"/><child link="arm_r_link4"/><origin xyz="0 0 0.1188"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link5"><inertial><origin xyz="0 0 0.15"/><mass value="0.5367"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint5" type="revolute"><parent link="arm_r_link4"/><child link="arm_r_link5"/><origin xyz="0 0 0.1111"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link6"><inertial><origin xyz="0 0 0.15"/><mass value="0.4899"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint6" type="revolute"><parent link="arm_r_link5"/><child link="arm_r_link6"/><origin xyz="0 0 0.1052"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="arm_r_link7"><inertial><origin xyz="0 0 0.15"/><mass value="0.4536"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="arm_r_joint7" type="revolute"><parent link="arm_r_link6"/><child link="arm_r_link7"/><origin xyz="0 0 0.1004"/><axis xyz="1 0 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="head_link1"><inertial><origin xyz="0 0 0.15"/><mass value="0.6"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="head_joint1" type="revolute"><parent link="torso_link2"/><child link="head_link1"/><origin xyz="0 0 0.0900"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
  <link name="head_link2"><inertial><origin xyz="0 0 0.15"/><mass value="0.4243"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.002"/></inertial></link>
  <joint name="head_joint2" type="revolute"><parent link="head_link1"/><child link="head_link2"/><origin xyz="0 0 0.0731"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="100" velocity="3"/></joint>
</robot>
