<?xml version="1.0"?>
<!-- A 4-dof test arm: a revolute joint about a skewed axis, a prismatic joint,
     a continuous joint and a revolute joint with a rotated origin. -->
<robot name="skew_prismatic">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0.3 0.4 0.866"/>
    <limit lower="-2" upper="2" velocity="3" effort="50"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0.05 0.02 0.2" rpy="0.1 0.2 0.3"/><mass value="1.5"/>
      <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.02"/></inertial>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.4" rpy="0.3 -0.2 0.1"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-0.2" upper="0.3" velocity="1" effort="100"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0 0.1 0.05" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.008"/></inertial>
  </link>
  <joint name="j3" type="continuous">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.2 0" rpy="1.5707963 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <link name="l3">
    <inertial><origin xyz="0.15 0 0.01" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.006" iyz="0" izz="0.006"/></inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.3 0 0" rpy="0 0.5 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" velocity="3" effort="20"/>
  </joint>
  <link name="l4">
    <inertial><origin xyz="0.1 0.01 0" rpy="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
</robot>
