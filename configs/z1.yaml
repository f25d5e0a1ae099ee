# Unitree Z1 (6 arm joints; gripper locked by load_robot) with the hybrid adaptive/robust controller of the paper (eqs. (6)–(20)): the same
# controller code as every other robot, only this YAML differs. Measured results: configs/README.md.
# Motors: z1_actuators.yaml: 50:1 (80:1 joint 2), KN = 3 (4.8) / 2 N·m/A, J = 0.1 (0.256) / 0.025 kg·m².
#
# Gains (one recipe for the zoo). With I = I_d each joint closes
#   M s³ + 2γM s² + K_N γ²Γ(γ²+κ) s + 2γκ K_N γ²Γ = 0,
# a slow real root ≈ −2γκ/(γ²+κ) and a fast pair of frequency ω ≈ √(γ²Γ(γ²+κ)K_N/M) whose decay
# is ≈ γ − γκ/(γ²+κ) whatever ω. We take γ² = 400, κ = 20 (γ = 20 ≥ max{1, κ}: the theorem's
# condition 1) holds): slow root −1.9 s⁻¹, fast-pair decay ≈ 19 s⁻¹.
# Γ is per joint, Γ_i = c·M_i/K_N,i with M_i = (0.206, 0.422, 0.401, 0.079, 0.047, 0.026) kg·m²,
# so every joint gets the same normalised loop: ω = √(c·γ²(γ²+κ)) = 130 rad/s for c = 0.1
# (220 rad/s for c = 0.3, 310 rad/s for c = 0.6), far below the sampling rate: the zero-order hold
# costs ω²Ts/4 ≤ 2.5 s⁻¹ of the 19 s⁻¹ decay at Ts = 1e-4 s. Here c = 0.3 on joints 1–4 and 0.6 on the light wrist joints 5–6 (with c = 0.1 the wrist joint 6, Kp = 21 N·m/rad, kept ≈ 4e-3 rad of error; c = 0.3 on joints 5–6 still left 1.3e-3 rad at 10 s).
# Stiffness: Kp = (495, 1013, 963, 189, 227, 125) N·m/rad vs nominal gravity torque up to 8 N·m (joint 3).
# σ = 5 lets α̂ learn the deviation (on the UR5, σ = 0.2 left the gravity offset: ≈ 2e-3 rad on the elbow
# after 3 s); the adaptation adds ≈ σ·K_N·|Φ_i|²/2 of stiffness on top.
# δ̂(0) = δ of the actuator file (a known bound); η small (δ̂ barely moves). Plain sgn(Ĩ) (no boundary
# layer): the relay moves I by ρTs/L ≈ 0.1–0.9 A per sample, zero-mean chatter that the reflected
# inertia filters; it also cancels the back-EMF of q̃̇ that the feedforward cannot (no q̇ measured).
# w_bar0: zero_w (w(0) = 0): I_d(0) = −γ²Γκ q̃(0) = −Kp q̃(0)/K_N, no filter kick at t = 0.
#
# Test bound (tests/test_zoo_scenarios.py): status ok, α̂ ∈ Π, last-quarter RMS of |q̃| < 3.0e-3 rad
# per joint and first-second RMS ≥ 5 × last-quarter RMS at 3 s; < 3.0e-3 rad and ≥ 10× at the full 10 s (slow).
name: z1
robot: z1                             # gripper locked by load_robot("z1")
actuators: z1_actuators.yaml
plant:
  inertia_scale: 1.1
  payload: {mass: 0.2, frame: link06}
  electrical: {voltage_limit: 24.0}
  # The Z1 URDF's <dynamics damping="1" friction="1"/> (2 and 2 on joint 2) are simulated
  # (plant.friction absent: the URDF's, Coulomb smoothed at the ε_f the plant step resolves,
  # smoothing: auto) and compensated by the law's friction columns (controller.friction:
  # auto; docs/friction.md).
trajectory:
  type: sinusoid
  offset: [0.0, 0.26178, -0.26178, 0.0, 0.0, 0.0]   # q_reference
  amplitude: [0.3, 0.2, 0.2, 0.3, 0.3, 0.3]
  frequency: [0.15, 0.2, 0.25, 0.3, 0.35, 0.4]
initial:
  q_offset: [0.03, -0.03, 0.03, -0.03, 0.03, -0.03]
  q_dot: desired
controller:
  name: hybrid
  # gains: auto designs every gain from the nominal model, the actuators and Ts
  # (docs/gain_design.md; `rledctl check configs/z1.yaml` lists them). The hand-tuned
  # gains this scenario used before (the rule in configs/README.md) were:
  # gains:
  #   kappa: 20
  #   gamma_sq: 400
  #   Gamma: [0.0206, 0.0264, 0.0402, 0.0118, 0.0142, 0.0078]
  #   sigma: 5
  #   eta: [1.0e-9, 1.0e-4, 1.0e-4]
  #   delta_hat0: [1.8e-4, 0.27, 1.1]
  #   saturate_voltage: true
  #   w_bar0: zero_w
  gains: auto
simulation:
  Ts: 1.0e-4
  duration: 10.0
  log_every: 10
  max_current: 200.0
  max_velocity: 20.0
