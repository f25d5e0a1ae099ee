# Actuators of the Unitree Z1 (example-robot-data z1.urdf; the gripper joint is locked by
# load_robot("z1") and has no motor here), one geared DC motor per arm joint.
# Source / rationale: the Z1 is a light 24 V arm (5.2 kg of links, 30–60 N·m joints in the URDF)
# built from compact brushless joint modules with planetary reductions. Unitree does not publish
# the motor constants used here; these are representative values for that class of module,
# with a two-stage ~50:1 planetary so the reflected rotor inertia is larger than the link
# inertia of most joints (D66 ≈ 8e-4 kg·m² at q_ref):
#   joints 1–3: Kt = 0.06 N·m/A, rotor 4.0e-5 kg·m², 50:1 (joint 2, the 60 N·m shoulder: 80:1)
#               -> KN = Ke = 3 (4.8) N·m/A, J = 0.10 (0.256) kg·m²; R = 0.6 Ω, L = 0.4 mH (0.67 ms)
#   joints 4–6: Kt = 0.04 N·m/A, rotor 1.0e-5 kg·m², 50:1
#               -> KN = Ke = 2 N·m/A, J = 0.025 kg·m²; R = 1.2 Ω, L = 0.8 mH (0.67 ms)
# Nominal (controller) L0, R0, Ke0 are 10–15 % off the true values, alternating in sign;
# KN0 and J0 equal the true values. 24 V supply: voltage_limit 24 V per joint.
# δ of eq. (16): max|L − L0| = 1.2e-4 H (0.8 mH × 15 %), max|R − R0| = 0.18 Ω (1.2 Ω × 15 %),
#   max|Ke − Ke0| = 0.72 V·s/rad (4.8 × 15 %)  ->  δ = (1.8e-4 H, 0.27 Ω, 1.1 V·s/rad) (1.5× margin).
delta: {L: 1.8e-4, R: 0.27, Ke: 1.1}

joints:
  joint1:
    motor: {Kt: 0.06, rotor_inertia: 4.0e-5, gear_ratio: 50}
    L: 0.4e-3
    R: 0.6
    voltage_limit: 24
    nominal: {L: 0.45e-3, R: 0.53, Ke: 2.6}     # +12.5 %, −12 %, −13 %
  joint2:
    motor: {Kt: 0.06, rotor_inertia: 4.0e-5, gear_ratio: 80}
    L: 0.4e-3
    R: 0.6
    voltage_limit: 24
    nominal: {L: 0.35e-3, R: 0.68, Ke: 5.5}     # −12.5 %, +13 %, +15 %
  joint3:
    motor: {Kt: 0.06, rotor_inertia: 4.0e-5, gear_ratio: 50}
    L: 0.4e-3
    R: 0.6
    voltage_limit: 24
    nominal: {L: 0.46e-3, R: 0.52, Ke: 2.65}    # +15 %, −13 %, −12 %
  joint4:
    motor: {Kt: 0.04, rotor_inertia: 1.0e-5, gear_ratio: 50}
    L: 0.8e-3
    R: 1.2
    voltage_limit: 24
    nominal: {L: 0.7e-3, R: 1.35, Ke: 2.25}     # −12.5 %, +12.5 %, +12.5 %
  joint5:
    motor: {Kt: 0.04, rotor_inertia: 1.0e-5, gear_ratio: 50}
    L: 0.8e-3
    R: 1.2
    voltage_limit: 24
    nominal: {L: 0.92e-3, R: 1.05, Ke: 1.76}    # +15 %, −12.5 %, −12 %
  joint6:
    motor: {Kt: 0.04, rotor_inertia: 1.0e-5, gear_ratio: 50}
    L: 0.8e-3
    R: 1.2
    voltage_limit: 24
    nominal: {L: 0.69e-3, R: 1.36, Ke: 2.24}    # −14 %, +13 %, +12 %
