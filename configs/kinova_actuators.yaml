# Actuators of the Kinova Jaco² 6-DoF (example-robot-data kinova.urdf, j2s6s200; joints 1, 4, 6
# are continuous), one geared DC motor per joint.
# Source / rationale: the Jaco² uses brushless actuators with harmonic drives on a 24 V bus:
# large KA-75+ modules for joints 1–3 (40/80/40 N·m in the URDF) and small KA-58 modules for the
# wrist (20 N·m). The constants are representative values for motors of those sizes behind
# harmonic drives (not Kinova's datasheet):
#   joints 1–3: Kt = 0.04 N·m/A, rotor 2.0e-5 kg·m², 160:1 -> KN = Ke = 6.4 N·m/A, J = 0.512 kg·m²
#               (80 N·m / 6.4 = 12.5 A peak), R = 0.5 Ω, L = 0.5 mH (L/R = 1 ms)
#   joints 4–6: Kt = 0.03 N·m/A, rotor 5.0e-6 kg·m², 100:1 -> KN = Ke = 3 N·m/A, J = 0.05 kg·m²
#               (20 N·m / 3 = 6.7 A peak), R = 1.0 Ω, L = 0.8 mH (L/R = 0.8 ms)
# The reflected rotor inertia dominates the wrist (D66 ≈ 8e-4 kg·m² at q_ref).
# Nominal (controller) L0, R0, Ke0 are 10–15 % off the true values, alternating in sign;
# KN0 and J0 equal the true values. 24 V supply: voltage_limit 24 V per joint.
# δ of eq. (16): max|L − L0| = 1.2e-4 H (0.8 mH × 15 %), max|R − R0| = 0.15 Ω (1.0 Ω × 15 %),
#   max|Ke − Ke0| = 0.96 V·s/rad (6.4 × 15 %)  ->  δ = (1.8e-4 H, 0.23 Ω, 1.5 V·s/rad) (1.5× margin).
delta: {L: 1.8e-4, R: 0.23, Ke: 1.5}

joints:
  j2s6s200_joint_1:
    motor: {Kt: 0.04, rotor_inertia: 2.0e-5, gear_ratio: 160}
    L: 0.5e-3
    R: 0.5
    voltage_limit: 24
    nominal: {L: 0.56e-3, R: 0.44, Ke: 5.6}     # +12 %, −12 %, −12.5 %
  j2s6s200_joint_2:
    motor: {Kt: 0.04, rotor_inertia: 2.0e-5, gear_ratio: 160}
    L: 0.5e-3
    R: 0.5
    voltage_limit: 24
    nominal: {L: 0.44e-3, R: 0.57, Ke: 7.3}     # −12 %, +14 %, +14 %
  j2s6s200_joint_3:
    motor: {Kt: 0.04, rotor_inertia: 2.0e-5, gear_ratio: 160}
    L: 0.5e-3
    R: 0.5
    voltage_limit: 24
    nominal: {L: 0.575e-3, R: 0.445, Ke: 5.65}  # +15 %, −11 %, −12 %
  j2s6s200_joint_4:
    motor: {Kt: 0.03, rotor_inertia: 5.0e-6, gear_ratio: 100}
    L: 0.8e-3
    R: 1.0
    voltage_limit: 24
    nominal: {L: 0.7e-3, R: 1.12, Ke: 3.4}      # −12.5 %, +12 %, +13 %
  j2s6s200_joint_5:
    motor: {Kt: 0.03, rotor_inertia: 5.0e-6, gear_ratio: 100}
    L: 0.8e-3
    R: 1.0
    voltage_limit: 24
    nominal: {L: 0.92e-3, R: 0.87, Ke: 2.64}    # +15 %, −13 %, −12 %
  j2s6s200_joint_6:
    motor: {Kt: 0.03, rotor_inertia: 5.0e-6, gear_ratio: 100}
    L: 0.8e-3
    R: 1.0
    voltage_limit: 24
    nominal: {L: 0.69e-3, R: 1.13, Ke: 3.36}    # −14 %, +13 %, +12 %
