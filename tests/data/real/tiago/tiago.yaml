# The TIAGo of FIGAROH's example log (README.md beside this file): example-robot-data's tiago
# (the zoo's `tiago`) with the torso and the seven arm joints actuated, the head, the wheels
# and the hand locked at 0. The log's joints are these eight, by the same names.
name: tiago_real_log
robot:
  source: tiago
  actuated_joints: [torso_lift_joint, arm_1_joint, arm_2_joint, arm_3_joint, arm_4_joint,
    arm_5_joint, arm_6_joint, arm_7_joint]
actuators: tiago_actuators.yaml
trajectory:
  type: sinusoid
  offset: [0.15, 0.2, 0.0, -0.5, 0.6, 0.0, 0.0, 0.0]
  amplitude: [0.0, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
  frequency: [0.2, 0.22, 0.24, 0.26, 0.28, 0.3, 0.32, 0.35]
controller: {name: hybrid, gains: auto}
simulation: {Ts: 0.0001, duration: 2.0, log_every: 10}
