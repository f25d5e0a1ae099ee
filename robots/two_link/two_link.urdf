<?xml version="1.0"?>
<!-- The canonical two-link arm of rledctl: two uniform solid rods (1 kg, 0.5 m, radius 0.02 m)
     moving in the vertical x-z plane, joints about +y, gravity along -z (a positive joint angle turns
     the link's x axis towards -z). Rotor inertia (0.5 kg m^2 per joint, joint side) is NOT in this
     file: it is the armature J of configs/two_link_actuators.yaml. Every number is explained in
     README.md beside this file (feasibility study, /tmp/feasibility). -->
<robot name="two_link">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" velocity="10" effort="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <!-- COM at mid-length; about the COM: ixx = m r^2/2, iyy = izz = m (3 r^2 + l^2)/12 -->
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0209333" iyz="0" izz="0.0209333"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" velocity="10" effort="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0209333" iyz="0" izz="0.0209333"/>
    </inertial>
  </link>
  <!-- tool frame at the tip of link2: the paper-case payload (0.2 kg point mass) sits here -->
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
