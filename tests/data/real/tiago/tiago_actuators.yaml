# TIAGo's torso and arm drives as FIGAROH's TIAGo example declares them (figaroh-examples,
# examples/tiago/identification.py: reduction_ratio, kmotor): the logged effort is the motor
# current [A] and the joint torque is gear_ratio × Kt × I, so K_N0 = gear_ratio·Kt:
#   torso 1 (its effort is a force [N]: Kt 1, gear 1), arm_1/2 100 × 0.136 = 13.6 N·m/A,
#   arm_3/4 100 × 0.087 = 8.7 N·m/A, arm_5/6/7 336 × 0.0613 = 20.6 N·m/A.
# FIGAROH's kmotor is negative for arm_3 … arm_7: the sign is the log's, declared with the effort
# (--effort current*1,1,1,-1,-1,-1,-1,-1), not here.
# The rotor inertias are not published: torso 1e-3 kg (a reflected mass),1e-6 kg·m² (arm_1…4) and 1e-7 kg·m² (arm_5…7) are
# placeholders (armature J = N²·rotor ≈ 0.01 kg·m²); the armature enters α_ak combined with the
# link inertias of its row and is identified with them.
# The electrics (L, R, voltage) are not in the log and not used by --mechanics-only beyond
# δ: representative values of 24 V drives of this size, with δ generous.
delta: {L: 1.0e-3, R: 1.0, Ke: 0.5}

joints:
  torso_lift_joint:
    motor: {Kt: 1, rotor_inertia: 1.0e-3, gear_ratio: 1}   # K_N0 = 1
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_1_joint:
    motor: {Kt: 0.136, rotor_inertia: 1e-06, gear_ratio: 100}   # K_N0 = 13.6
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_2_joint:
    motor: {Kt: 0.136, rotor_inertia: 1e-06, gear_ratio: 100}   # K_N0 = 13.6
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_3_joint:
    motor: {Kt: 0.087, rotor_inertia: 1e-06, gear_ratio: 100}   # K_N0 = 8.7
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_4_joint:
    motor: {Kt: 0.087, rotor_inertia: 1e-06, gear_ratio: 100}   # K_N0 = 8.7
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_5_joint:
    motor: {Kt: 0.0613, rotor_inertia: 1e-07, gear_ratio: 336}   # K_N0 = 20.6
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_6_joint:
    motor: {Kt: 0.0613, rotor_inertia: 1e-07, gear_ratio: 336}   # K_N0 = 20.6
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
  arm_7_joint:
    motor: {Kt: 0.0613, rotor_inertia: 1e-07, gear_ratio: 336}   # K_N0 = 20.6
    L: 2.0e-3
    R: 2.0
    voltage_limit: 24
