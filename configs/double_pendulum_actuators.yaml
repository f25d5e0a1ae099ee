# Actuators of the double pendulum (example-robot-data double_pendulum.urdf: two links of 0.27 and
# 0.33 kg, 0.7 kg in all; no joint limits, no effort limits), one geared DC motor per joint.
# Source / rationale: a bench-top pendulum of this size is typically driven by small 12 V brushed
# gear motors (a 22–26 mm motor with a ~50:1 planetary head). Representative values:
#   Kt = 0.02 N·m/A, rotor 5.0e-6 kg·m², 50:1 -> KN = Ke = 1.0 N·m/A, J = 0.0125 kg·m²
#   R = 2.0 Ω, L = 1.0 mH (L/R = 0.5 ms). Peak gravity torque ≈ 0.75 N·m (joint 1) -> 0.75 A.
# The reflected rotor inertia is comparable to the links' (D11 ≈ 0.015, D22 ≈ 0.005 kg·m²).
# Nominal (controller) L0, R0, Ke0 are 10–15 % off the true values, in opposite directions on
# the two joints; KN0 and J0 equal the true values. 12 V supply: voltage_limit 12 V.
# δ of eq. (16): max|L − L0| = 1.5e-4 H, max|R − R0| = 0.3 Ω, max|Ke − Ke0| = 0.15 V·s/rad
#   -> δ = (2.25e-4 H, 0.45 Ω, 0.23 V·s/rad) (1.5× margin).
delta: {L: 2.25e-4, R: 0.45, Ke: 0.23}

joints:
  joint1:
    motor: {Kt: 0.02, rotor_inertia: 5.0e-6, gear_ratio: 50}
    L: 1.0e-3
    R: 2.0
    voltage_limit: 12
    nominal: {L: 1.15e-3, R: 1.75, Ke: 0.87}    # +15 %, −12.5 %, −13 %
  joint2:
    motor: {Kt: 0.02, rotor_inertia: 5.0e-6, gear_ratio: 50}
    L: 1.0e-3
    R: 2.0
    voltage_limit: 12
    nominal: {L: 0.88e-3, R: 2.3, Ke: 1.15}     # −12 %, +15 %, +15 %
