<?xml version="1.0"?>
<!-- A 4-dof arm (base yaw, shoulder, elbow and wrist pitch) of aluminium tubes with their
     motors, written for rledctl's xacro tests in the way ROS description packages write
     arms: properties, math, macros from another package found with $(find), arguments. -->
<robot name="demo_arm" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="prefix" default=""/>
  <xacro:arg name="payload_mass" default="0.4"/>
  <xacro:arg name="with_gripper" default="false"/>
  <xacro:property name="prefix" value="$(arg prefix)"/>

  <xacro:include filename="$(find demo_arm_common)/urdf/link_macros.xacro"/>

  <!-- dimensions [m] and motor masses [kg] -->
  <xacro:property name="base_height" value="0.12"/>
  <xacro:property name="upper_length" value="0.42"/>
  <xacro:property name="fore_length" value="0.36"/>
  <xacro:property name="wrist_length" value="0.11"/>
  <xacro:property name="wall" value="0.003"/>
  <xacro:property name="joint_limit" value="${radians(170)}"/>

  <link name="${prefix}base_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="3.2"/>
      <inertia ixx="0.011" ixy="0" ixz="0" iyy="0.011" iyz="0" izz="0.014"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://demo_arm_description/meshes/base.stl"/></geometry>
    </visual>
  </link>

  <xacro:tube_link name="${prefix}turret" r_o="0.05" t="${wall}" L="${base_height}" m_motor="1.6"/>
  <xacro:tube_link name="${prefix}upper_arm" r_o="0.045" t="${wall}" L="${upper_length}" m_motor="1.3"/>
  <xacro:tube_link name="${prefix}forearm" r_o="0.035" t="${wall}" L="${fore_length}" m_motor="0.8"/>
  <xacro:tube_link name="${prefix}wrist" r_o="0.03" t="${wall}" L="${wrist_length}" m_motor="0.45"/>

  <xacro:arm_joint name="${prefix}base_yaw" parent="${prefix}base_link" child="${prefix}turret"
                   xyz="0 0 0.08" axis="0 0 1" limit="${joint_limit}" effort="60" velocity="2.0"/>
  <xacro:arm_joint name="${prefix}shoulder" parent="${prefix}turret" child="${prefix}upper_arm"
                   xyz="0 0.06 ${base_height}" axis="0 1 0" limit="${radians(120)}" effort="90"
                   velocity="2.0"/>
  <xacro:arm_joint name="${prefix}elbow" parent="${prefix}upper_arm" child="${prefix}forearm"
                   xyz="0 -0.055 ${upper_length}" axis="0 1 0" limit="${radians(150)}" effort="45"
                   velocity="2.5"/>
  <xacro:arm_joint name="${prefix}wrist_pitch" parent="${prefix}forearm" child="${prefix}wrist"
                   xyz="0 0.045 ${fore_length}" axis="0 1 0" limit="${joint_limit}" effort="12"
                   velocity="3.0"/>

  <!-- the payload at the tool point: a sphere of radius 3 cm -->
  <joint name="${prefix}tool_mount" type="fixed">
    <parent link="${prefix}wrist"/>
    <child link="${prefix}payload"/>
    <origin xyz="0 0 ${wrist_length}"/>
  </joint>
  <link name="${prefix}payload">
    <inertial>
      <origin xyz="0 0 0.03"/>
      <mass value="$(arg payload_mass)"/>
      <xacro:property name="i_ball" value="${2 / 5 * $(arg payload_mass) * 0.03**2}"/>
      <inertia ixx="${i_ball}" ixy="0" ixz="0" iyy="${i_ball}" iyz="0" izz="${i_ball}"/>
    </inertial>
  </link>

  <xacro:if value="$(arg with_gripper)">
    <xacro:include filename="$(find demo_gripper)/urdf/gripper.xacro"/>
    <xacro:demo_gripper prefix="${prefix}" parent="${prefix}payload"/>
  </xacro:if>
</robot>
