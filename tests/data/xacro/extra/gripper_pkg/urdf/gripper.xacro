<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- a rigid gripper body (fingers fixed) bolted to ${parent} -->
  <xacro:macro name="demo_gripper" params="prefix parent">
    <joint name="${prefix}gripper_mount" type="fixed">
      <parent link="${parent}"/>
      <child link="${prefix}gripper"/>
      <origin xyz="0 0 0.06" rpy="0 0 ${pi / 2}"/>
    </joint>
    <link name="${prefix}gripper">
      <inertial>
        <origin xyz="0.003 0 0.035"/>
        <mass value="0.72"/>
        <inertia ixx="9.1e-4" ixy="1.2e-5" ixz="-2.0e-5" iyy="7.4e-4" iyz="0" izz="4.6e-4"/>
      </inertial>
    </link>
  </xacro:macro>
</robot>
