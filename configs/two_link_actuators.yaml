# Actuators of the canonical two-link arm (robots/two_link/two_link.urdf). Our choice: the motor data
# of the paper's reference [16] are not available (see robots/two_link/README.md for the reasoning and
# the feasibility results). All values are joint side (after the gearbox). SI units.
#
# Geared DC motor, e.g. torque constant 0.01 N·m/A and rotor 5e-5 kg·m² behind a 100:1 gearbox:
#   KN = 0.01 * 100 = 1 N·m/A, Ke = KN = 1 V·s/rad (SI), J = 5e-5 * 100² = 0.5 kg·m².
# The nominal values (what the controller believes) are 10–15 % off the true ones, in opposite
# directions on the two joints, so the robust term of eq. (17) has real work to do.
# Practical drive (not the paper case): a 48 V supply, |u| <= 48 V per joint, i.e.
#   voltage_limit: 48      # [V] — set it in the practical scenario only; the paper case has no saturation.

delta: {L: 2.0e-4, R: 0.2, Ke: 0.2}   # δ1 [H], δ2 [Ω], δ3 [V·s/rad] of eq. (16): ≥ max|true − nominal| = 1.5e-4 H, 0.15 Ω, 0.15 V·s/rad (+1/3 margin)

joints:
  joint1:
    L: 1.0e-3     # true armature inductance [H]; L/R = 1 ms = 10·Ts at Ts = 1e-4 s; ρ·Ts/L ≈ 1.9 A chatter (README)
    R: 1.0        # true armature resistance [Ω]
    KN: 1.0       # true torque constant, joint side [N·m/A] (0.01 N·m/A motor × 100:1)
    Ke: 1.0       # true back-EMF constant, joint side [V·s/rad] (= KN in SI units)
    J: 0.5        # rotor inertia, joint side [kg·m²] (5e-5 × 100²); keeps the fast mode at ≈181 rad/s so Ts = 1e-4 s works
    nominal: {L: 0.9e-3, R: 1.15, Ke: 0.85}    # controller's L0 [H] (−10 %), R0 [Ω] (+15 %), Ke0 [V·s/rad] (−15 %); KN0, J0 = true
  joint2:
    L: 1.0e-3     # true [H]
    R: 1.0        # true [Ω]
    KN: 1.0       # true [N·m/A]
    Ke: 1.0       # true [V·s/rad]
    J: 0.5        # rotor inertia, joint side [kg·m²]
    nominal: {L: 1.15e-3, R: 0.85, Ke: 1.15}   # L0 [H] (+15 %), R0 [Ω] (−15 %), Ke0 [V·s/rad] (+15 %); KN0, J0 = true
