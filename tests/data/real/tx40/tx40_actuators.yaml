# The TX40's drives. The log's effort is the joint torque [N·m] (README.md: FIGAROH's example
# multiplies the published motor torques by the reduction ratios), so K_N0 only sets the unit
# of the current domain: Kt = 1 N·m/A (the drives' torque constants are not published; a
# "current" here is the motor torque in N·m) and gear_ratio = FIGAROH's reduction_ratio
# (32, 32, 45, 48, 45, 32; joint 4's sign is the log's, applied in make_log.py).
# The rotor inertias are the armatures FIGAROH's TX40 example declares (TX40_config.yaml, Ia:
# 0.362, 0.362, 0.0988, 0.0313, 0.0468, 0.0105 kg·m² at the joint) divided by N²; the armature
# enters α_ak combined with its row's link inertias and is identified with them.
# Motor 6 also turns with joint 5 (the coupled wrist: q_m6 = 32·(q5 + q6)); its inertia's
# cross terms (0.0096·q̈6 on row 5, ·q̈5 on row 6) are not in rledctl's diagonal armature.
# The electrics (L, R, voltage) are not in the log and not used by --mechanics-only beyond δ:
# representative values of drives of this size, δ generous.
delta: {L: 1.0e-3, R: 1.0, Ke: 0.5}

joints:
  joint_1:
    motor: {Kt: 1.0, rotor_inertia: 3.5352e-04, gear_ratio: 32}   # J = 0.362 kg·m²
    L: 2.0e-3
    R: 1.0
    voltage_limit: 300
  joint_2:
    motor: {Kt: 1.0, rotor_inertia: 3.5352e-04, gear_ratio: 32}   # J = 0.362 kg·m²
    L: 2.0e-3
    R: 1.0
    voltage_limit: 300
  joint_3:
    motor: {Kt: 1.0, rotor_inertia: 4.8790e-05, gear_ratio: 45}   # J = 0.0988 kg·m²
    L: 2.0e-3
    R: 1.0
    voltage_limit: 300
  joint_4:
    motor: {Kt: 1.0, rotor_inertia: 1.3585e-05, gear_ratio: 48}   # J = 0.0313 kg·m²
    L: 2.0e-3
    R: 1.0
    voltage_limit: 300
  joint_5:
    motor: {Kt: 1.0, rotor_inertia: 2.3111e-05, gear_ratio: 45}   # J = 0.0468 kg·m²
    L: 2.0e-3
    R: 1.0
    voltage_limit: 300
  joint_6:
    motor: {Kt: 1.0, rotor_inertia: 1.0254e-05, gear_ratio: 32}   # J = 0.0105 kg·m²
    L: 2.0e-3
    R: 1.0
    voltage_limit: 300
