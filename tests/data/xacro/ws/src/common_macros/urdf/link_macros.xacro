<?xml version="1.0"?>
<robot xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- aluminium 6061 -->
  <xacro:property name="rho_aluminium" value="2700.0"/>

  <!-- inertial of a tube (outer radius r_o, wall t, length L along z from the origin) with a
       motor housing of mass m_motor (a solid cylinder of radius r_o, length 2 r_o) at z = 0 -->
  <xacro:macro name="tube_inertial" params="r_o t L m_motor">
    <xacro:property name="r_i" value="${r_o - t}"/>
    <xacro:property name="m_tube" value="${pi * (r_o**2 - r_i**2) * L * rho_aluminium}"/>
    <xacro:property name="m" value="${m_tube + m_motor}"/>
    <xacro:property name="z_c" value="${m_tube * L / 2 / m}"/>
    <!-- about the centre of mass: each part's own inertia plus its parallel-axis term -->
    <xacro:property name="i_tube" value="${m_tube / 12 * (3 * (r_o**2 + r_i**2) + L**2)}"/>
    <xacro:property name="i_motor" value="${m_motor / 12 * (3 * r_o**2 + (2 * r_o)**2)}"/>
    <xacro:property name="i_xx" value="${i_tube + m_tube * (L / 2 - z_c)**2 + i_motor + m_motor * z_c**2}"/>
    <xacro:property name="i_zz" value="${m_tube / 2 * (r_o**2 + r_i**2) + m_motor / 2 * r_o**2}"/>
    <inertial>
      <origin xyz="0 0 ${z_c}" rpy="0 0 0"/>
      <mass value="${m}"/>
      <inertia ixx="${i_xx}" ixy="0" ixz="0" iyy="${i_xx}" iyz="0" izz="${i_zz}"/>
    </inertial>
  </xacro:macro>

  <xacro:macro name="tube_link" params="name r_o t L m_motor">
    <link name="${name}">
      <xacro:tube_inertial r_o="${r_o}" t="${t}" L="${L}" m_motor="${m_motor}"/>
      <visual>
        <origin xyz="0 0 ${L / 2}" rpy="0 0 0"/>
        <geometry><cylinder radius="${r_o}" length="${L}"/></geometry>
      </visual>
    </link>
  </xacro:macro>

  <xacro:macro name="arm_joint" params="name parent child xyz axis limit effort velocity">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${xyz}" rpy="0 0 0"/>
      <axis xyz="${axis}"/>
      <limit lower="${-limit}" upper="${limit}" effort="${effort}" velocity="${velocity}"/>
    </joint>
  </xacro:macro>
</robot>
