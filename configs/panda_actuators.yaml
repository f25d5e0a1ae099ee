# Actuators of the Franka Emika Panda (example-robot-data panda.urdf; the two fingers are locked
# by load_robot("panda") and have no motor here), one geared DC motor per arm joint.
# Source / rationale: the Panda's joints are brushless motors behind ~100:1 strain-wave-type
# reductions on a 48 V bus; joints 1–4 are the large drives (87 N·m in the URDF), joints 5–7 the
# small wrist drives (12 N·m). Representative motor data for those sizes (not Franka's datasheet):
#   large: Kt = 0.10 N·m/A, rotor 6.0e-5 kg·m², 100:1  -> KN = Ke = 10 N·m/A, J = 0.60 kg·m²
#          (87 N·m / 10 = 8.7 A peak), R = 0.5 Ω, L = 0.8 mH (L/R = 1.6 ms)
#   small: Kt = 0.04 N·m/A, rotor 1.0e-5 kg·m², 100:1  -> KN = Ke = 4 N·m/A, J = 0.10 kg·m²
#          (12 N·m / 4 = 3 A peak), R = 1.5 Ω, L = 1.5 mH (L/R = 1 ms)
# The reflected rotor inertia dominates the wrist (D77 ≈ 0.007 kg·m² at q_ref) and keeps D + J
# well conditioned (eigenvalues ≈ 0.10 … 2.6 kg·m² at q_ref).
# Nominal (controller) L0, R0, Ke0 are 10–15 % off the true values, alternating in sign;
# KN0 and J0 equal the true values. voltage_limit 48 V per joint.
# δ of eq. (16): max|L − L0| = 2.25e-4 H (1.5 mH × 15 %), max|R − R0| = 0.225 Ω (1.5 Ω × 15 %),
#   max|Ke − Ke0| = 1.5 V·s/rad (10 × 15 %)  ->  δ = (3.4e-4 H, 0.34 Ω, 2.3 V·s/rad) (1.5× margin).
delta: {L: 3.4e-4, R: 0.34, Ke: 2.3}

joints:
  panda_joint1:
    motor: {Kt: 0.10, rotor_inertia: 6.0e-5, gear_ratio: 100}
    L: 0.8e-3
    R: 0.5
    voltage_limit: 48
    nominal: {L: 0.9e-3, R: 0.44, Ke: 8.6}      # +12.5 %, −12 %, −14 %
  panda_joint2:
    motor: {Kt: 0.10, rotor_inertia: 6.0e-5, gear_ratio: 100}
    L: 0.8e-3
    R: 0.5
    voltage_limit: 48
    nominal: {L: 0.7e-3, R: 0.57, Ke: 11.5}     # −12.5 %, +14 %, +15 %
  panda_joint3:
    motor: {Kt: 0.10, rotor_inertia: 6.0e-5, gear_ratio: 100}
    L: 0.8e-3
    R: 0.5
    voltage_limit: 48
    nominal: {L: 0.9e-3, R: 0.45, Ke: 8.8}      # +12.5 %, −10 %, −12 %
  panda_joint4:
    motor: {Kt: 0.10, rotor_inertia: 6.0e-5, gear_ratio: 100}
    L: 0.8e-3
    R: 0.5
    voltage_limit: 48
    nominal: {L: 0.69e-3, R: 0.56, Ke: 11.2}    # −14 %, +12 %, +12 %
  panda_joint5:
    motor: {Kt: 0.04, rotor_inertia: 1.0e-5, gear_ratio: 100}
    L: 1.5e-3
    R: 1.5
    voltage_limit: 48
    nominal: {L: 1.7e-3, R: 1.3, Ke: 3.5}       # +13 %, −13 %, −12.5 %
  panda_joint6:
    motor: {Kt: 0.04, rotor_inertia: 1.0e-5, gear_ratio: 100}
    L: 1.5e-3
    R: 1.5
    voltage_limit: 48
    nominal: {L: 1.3e-3, R: 1.7, Ke: 4.5}       # −13 %, +13 %, +12.5 %
  panda_joint7:
    motor: {Kt: 0.04, rotor_inertia: 1.0e-5, gear_ratio: 100}
    L: 1.5e-3
    R: 1.5
    voltage_limit: 48
    nominal: {L: 1.68e-3, R: 1.32, Ke: 3.55}    # +12 %, −12 %, −11 %
