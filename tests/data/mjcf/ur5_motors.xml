<!--
  A 6-dof arm in MJCF for rledctl's tests: the UR5's kinematics and link inertias as
  example-robot-data's ur5_robot.urdf gives them (ur_description, BSD-3-Clause, Universal
  Robots / ROS-Industrial), written by hand as MuJoCo XML, with what a MuJoCo model adds:
  torque motors behind a 101:1 reduction (ctrlrange in motor N·m: 1.485·101 = 150 N·m on the
  shoulder and elbow, 0.2772·101 = 28 N·m on the wrist, the UR5's effort limits), rotor
  inertias reflected to the joints (armature = 1.8e-5 / 6e-6 kg·m² · 101²), viscous joint
  damping, a tool flange with products of inertia (fullinertia) and a gripper body whose
  inertia MuJoCo and Pinocchio infer from its geoms. Angles in degrees (compiler default),
  except keyframe qpos (radians, as MuJoCo reads them).
-->
<mujoco model="ur5_motors">
  <compiler angle="degree" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001"/>

  <default>
    <joint axis="0 1 0" range="-360 360"/>
    <geom contype="0" conaffinity="0"/>
    <default class="size3">
      <joint armature="0.18362" damping="0.8"/>
      <motor gear="101" ctrlrange="-1.485 1.485"/>
    </default>
    <default class="size1">
      <joint armature="0.061206" damping="0.25"/>
      <motor gear="101" ctrlrange="-0.2772 0.2772"/>
    </default>
    <default class="visual">
      <geom group="2" density="0"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3"/>
    <body name="base_link">
      <inertial pos="0 0 0" mass="4" diaginertia="0.00443333156 0.00443333156 0.0072"/>
      <geom class="visual" type="cylinder" size="0.075 0.04" pos="0 0 0.04"/>
      <body name="shoulder_link" pos="0 0 0.089159">
        <joint name="shoulder_pan_joint" class="size3" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="3.7" diaginertia="0.010267495893 0.010267495893 0.00666"/>
        <geom class="visual" type="cylinder" size="0.06 0.07"/>
        <body name="upper_arm_link" pos="0 0.13585 0" quat="0.7071067811865476 0 0.7071067811865476 0">
          <joint name="shoulder_lift_joint" class="size3"/>
          <inertial pos="0 0 0.28" mass="8.393" diaginertia="0.22689067591 0.22689067591 0.0151074"/>
          <geom class="visual" type="capsule" fromto="0 0 0 0 0 0.425" size="0.054"/>
          <body name="forearm_link" pos="0 -0.1197 0.425">
            <joint name="elbow_joint" class="size3" range="-180 180"/>
            <inertial pos="0 0 0.25" mass="2.275" diaginertia="0.049443313556 0.049443313556 0.004095"/>
            <geom class="visual" type="capsule" fromto="0 0 0 0 0 0.39225" size="0.04"/>
            <body name="wrist_1_link" pos="0 0 0.39225" quat="0.7071067811865476 0 0.7071067811865476 0">
              <joint name="wrist_1_joint" class="size1"/>
              <inertial pos="0 0 0" mass="1.219" diaginertia="0.111172755531 0.111172755531 0.21942"/>
              <body name="wrist_2_link" pos="0 0.093 0">
                <joint name="wrist_2_joint" class="size1" axis="0 0 1"/>
                <inertial pos="0 0 0" mass="1.219" diaginertia="0.111172755531 0.111172755531 0.21942"/>
                <body name="wrist_3_link" pos="0 0 0.09465">
                  <joint name="wrist_3_joint" class="size1" limited="false"/>
                  <inertial pos="0 0 0" mass="0.1879" diaginertia="0.0171364731454 0.0171364731454 0.033822"/>
                  <body name="tool_flange" pos="0 0.0823 0" euler="-90 0 0">
                    <inertial pos="0.004 -0.003 0.021" mass="0.42"
                              fullinertia="0.00061 0.00058 0.00043 0.000021 -0.000034 0.000017"/>
                    <body name="gripper" pos="0 0 0.045" euler="0 0 30">
                      <geom type="box" size="0.04 0.025 0.02" pos="0 0 0.02" mass="0.55"/>
                      <geom type="capsule" fromto="0.025 0 0.04 0.025 0 0.1" size="0.008" mass="0.06"/>
                      <geom type="capsule" fromto="-0.025 0 0.04 -0.025 0 0.1" size="0.008" mass="0.06"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="shoulder_pan" class="size3" joint="shoulder_pan_joint"/>
    <motor name="shoulder_lift" class="size3" joint="shoulder_lift_joint"/>
    <motor name="elbow" class="size3" joint="elbow_joint"/>
    <motor name="wrist_1" class="size1" joint="wrist_1_joint"/>
    <motor name="wrist_2" class="size1" joint="wrist_2_joint"/>
    <general name="wrist_3" class="size1" joint="wrist_3_joint" gainprm="1"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
