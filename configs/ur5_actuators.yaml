# Actuators of the UR5 (example-robot-data ur5_robot.urdf), one geared DC motor per joint.
# Source / rationale: UR CB-series joints are frameless motors behind ~100:1 strain-wave
# (harmonic) drives on a 48 V bus; base, shoulder and elbow are the large "size 3" joints
# (150 N·m in the URDF), the three wrists the small "size 1" joints (28 N·m). The motor data are
# representative values for motors of that size, not UR's datasheet:
#   size 3: Kt = 0.125 N·m/A, rotor 1.0e-4 kg·m², 101:1  -> KN = Ke = 12.6 N·m/A, J = 1.02 kg·m²
#           (150 N·m / 12.6 = 12 A peak), R = 0.35 Ω, L = 0.6 mH (L/R = 1.7 ms)
#   size 1: Kt = 0.07 N·m/A, rotor 2.0e-5 kg·m², 101:1   -> KN = Ke = 7.07 N·m/A, J = 0.204 kg·m²
#           (28 N·m / 7.07 = 4 A peak), R = 1.0 Ω, L = 1.2 mH (L/R = 1.2 ms)
# No current_limit is given: the 10 s scenario's start-up (q̃(0) = 0.03 rad, gains: auto) draws
# up to 55 A on the 12 A joints and 16 A on the 4 A ones. Add `current_limit: 12` (or 4) per
# joint to have rledctl check / simulate flag it and rledctl tune respect it.
# The reflected rotor inertia dominates the wrist inertia (D66 ≈ 0.017 kg·m²) and keeps D + J
# well conditioned (eigenvalues 0.22 … 5.6 kg·m² at q_ref), which is what lets one set of
# gains (scaled per joint by Γ_i ∝ M_i / K_N,i) work at Ts = 1e-4 s.
# Nominal (controller) L0, R0, Ke0 are 10–15 % off the true values, alternating in sign;
# KN0 and J0 equal the true values. 48 V supply: voltage_limit 48 V per joint.
# δ of eq. (16) (largest |true − nominal| over the joints, ×1.5 margin, rounded up):
#   max|L − L0| = 1.8e-4 H (wrist 1.2 mH × 15 %), max|R − R0| = 0.15 Ω (wrist 1.0 Ω × 15 %),
#   max|Ke − Ke0| = 1.68 V·s/rad (12.6 → 14.3)  ->  δ = (2.7e-4 H, 0.23 Ω, 2.9 V·s/rad) (≥ 1.5×, 1.5×, 1.7×).
delta: {L: 2.7e-4, R: 0.23, Ke: 2.9}

joints:
  shoulder_pan_joint:
    motor: {Kt: 0.125, rotor_inertia: 1.0e-4, gear_ratio: 101}
    L: 0.6e-3
    R: 0.35
    voltage_limit: 48
    nominal: {L: 0.66e-3, R: 0.30, Ke: 11.0}      # +10 %, −14 %, −13 % (true Ke = 12.625)
  shoulder_lift_joint:
    motor: {Kt: 0.125, rotor_inertia: 1.0e-4, gear_ratio: 101}
    L: 0.6e-3
    R: 0.35
    voltage_limit: 48
    nominal: {L: 0.52e-3, R: 0.40, Ke: 14.3}      # −13 %, +14 %, +13 %
  elbow_joint:
    motor: {Kt: 0.125, rotor_inertia: 1.0e-4, gear_ratio: 101}
    L: 0.6e-3
    R: 0.35
    voltage_limit: 48
    nominal: {L: 0.69e-3, R: 0.31, Ke: 11.2}      # +15 %, −11 %, −11 %
  wrist_1_joint:
    motor: {Kt: 0.07, rotor_inertia: 2.0e-5, gear_ratio: 101}
    L: 1.2e-3
    R: 1.0
    voltage_limit: 48
    nominal: {L: 1.02e-3, R: 1.15, Ke: 7.9}       # −15 %, +15 %, +12 % (true Ke = 7.07)
  wrist_2_joint:
    motor: {Kt: 0.07, rotor_inertia: 2.0e-5, gear_ratio: 101}
    L: 1.2e-3
    R: 1.0
    voltage_limit: 48
    nominal: {L: 1.35e-3, R: 0.88, Ke: 6.2}       # +13 %, −12 %, −12 %
  wrist_3_joint:
    motor: {Kt: 0.07, rotor_inertia: 2.0e-5, gear_ratio: 101}
    L: 1.2e-3
    R: 1.0
    voltage_limit: 48
    nominal: {L: 1.06e-3, R: 1.12, Ke: 8.0}       # −12 %, +12 %, +13 %
