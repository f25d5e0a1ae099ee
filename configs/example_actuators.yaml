# Example actuator set for the two_link robot (robots/two_link): one DC motor per joint.
#
# Load with:  rledctl.load_actuators("configs/example_actuators.yaml", load_robot("two_link"))
#
# Plant (paper eqs (1)-(2)):  (D(q) + J) q̈ + C q̇ + G = K_N I,   L İ + R I + K_e q̇ = u
# Every value is on the joint side, SI units. `nominal:` is what the controller believes
# (L0, R0, Ke0 of eq. (16)); a value missing there defaults to the true one.

# δ_i = delta_margin · max|true − nominal| (eq. (16)) since no explicit `delta:` is given.
# With the values below: δ1 = 1.5·1.5e-4 H, δ2 = 1.5·0.15 Ω, δ3 = 1.5·0.15 V·s/rad.
delta_margin: 1.5
# delta: {L: 2.5e-4, R: 0.25, Ke: 0.25}   # alternatively explicit bounds δ1 [H], δ2 [Ω], δ3 [V·s/rad]

joints:
  joint1:
    # direct form: torque constant, back-EMF constant and rotor inertia already on the joint side
    L: 1.0e-3              # true armature inductance [H]
    R: 1.0                 # true armature resistance [Ω]
    KN: 1.0                # true torque constant [N·m/A]
    Ke: 1.0                # true back-EMF constant [V·s/rad] (= KN for an ideal motor in SI)
    J: 0.05                # rotor inertia reflected to the joint [kg·m²]
    voltage_limit: 48      # supply voltage [V]
    nominal: {L: 0.9e-3, R: 1.1, Ke: 0.9}    # 10 % off the true values

  joint2:
    # motor-and-gear form: KN = Kt·N = 1.0 N·m/A, Ke = Kb·N = 1.0 V·s/rad,
    # J = rotor_inertia·N² = 0.05 kg·m²
    motor: {Kt: 0.02, Kb: 0.02, rotor_inertia: 2.0e-5, gear_ratio: 50}
    L: 1.0e-3              # [H]
    R: 1.0                 # [Ω]
    voltage_limit: 48      # [V]
    nominal: {L: 1.15e-3, R: 0.85, Ke: 1.15}  # 15 % off the true values
