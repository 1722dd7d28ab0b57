<?xml version="1.0"?>
<!-- The paper's robot (Yang, Constantinescu, Shi, Section V): a planar 2-DOF arm in the
     horizontal plane, revolute joints about z, point masses m1 = 1 kg and m2 = 1.5 kg at the
     tips of links l1 = 2 m and l2 = 1 m. Gravity (-z) is normal to the plane, so g(q) = 0. -->
<robot name="planar_2dof">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="1000" velocity="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="ee"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee"/>
</robot>
