# double pendulum (2 joints; the URDF has no joint limits, q = 0 is upright) with the hybrid adaptive/robust controller of the paper (eqs. (6)–(20)): the same
# controller code as every other robot, only this YAML differs. Measured results: configs/README.md.
# Motors: double_pendulum_actuators.yaml: 50:1, KN = 1 N·m/A, J = 0.0125 kg·m².
#
# Gains (one recipe for the zoo). With I = I_d each joint closes
#   M s³ + 2γM s² + K_N γ²Γ(γ²+κ) s + 2γκ K_N γ²Γ = 0,
# a slow real root ≈ −2γκ/(γ²+κ) and a fast pair of frequency ω ≈ √(γ²Γ(γ²+κ)K_N/M) whose decay
# is ≈ γ − γκ/(γ²+κ) whatever ω. We take γ² = 400, κ = 20 (γ = 20 ≥ max{1, κ}: the theorem's
# condition 1) holds): slow root −1.9 s⁻¹, fast-pair decay ≈ 19 s⁻¹.
# Γ is per joint, Γ_i = c·M_i/K_N,i with M_i = (0.028, 0.017) kg·m²,
# so every joint gets the same normalised loop: ω = √(c·γ²(γ²+κ)) = 130 rad/s for c = 0.1
# (220 rad/s for c = 0.3, 310 rad/s for c = 0.6), far below the sampling rate: the zero-order hold
# costs ω²Ts/4 ≤ 2.5 s⁻¹ of the 19 s⁻¹ decay at Ts = 1e-4 s. Here c = 0.3 on both joints.
# Stiffness: Kp = (67, 41) N·m/rad vs gravity torque up to 0.75 N·m.
# σ = 5 lets α̂ learn the deviation (on the UR5, σ = 0.2 left the gravity offset: ≈ 2e-3 rad on the elbow
# after 3 s); the adaptation adds ≈ σ·K_N·|Φ_i|²/2 of stiffness on top.
# δ̂(0) = δ of the actuator file (a known bound); η small (δ̂ barely moves). Plain sgn(Ĩ) (no boundary
# layer): the relay moves I by ρTs/L ≈ 0.1–0.9 A per sample, zero-mean chatter that the reflected
# inertia filters; it also cancels the back-EMF of q̃̇ that the feedforward cannot (no q̇ measured).
# w_bar0: zero_w (w(0) = 0): I_d(0) = −γ²Γκ q̃(0) = −Kp q̃(0)/K_N, no filter kick at t = 0.
#
# Test bound (tests/test_zoo_scenarios.py): status ok, α̂ ∈ Π, last-quarter RMS of |q̃| < 5.0e-4 rad
# per joint and first-second RMS ≥ 5 × last-quarter RMS at 3 s; < 2.0e-4 rad and ≥ 10× at the full 10 s (slow).
name: double_pendulum
robot: double_pendulum
actuators: double_pendulum_actuators.yaml
plant:
  inertia_scale: 1.1
  payload: {mass: 0.05, frame: link2}
  electrical: {voltage_limit: 12.0}
trajectory:
  type: sinusoid
  offset: [0.0, 0.0]
  amplitude: [0.4, 0.4]
  frequency: [0.2, 0.3]
initial:
  q_offset: [0.03, -0.03]
  q_dot: desired
controller:
  name: hybrid
  # gains: auto designs every gain from the nominal model, the actuators and Ts
  # (docs/gain_design.md; `rledctl check configs/double_pendulum.yaml` lists them). The hand-tuned
  # gains this scenario used before (the rule in configs/README.md) were:
  # gains:
  #   kappa: 20
  #   gamma_sq: 400
  #   Gamma: [0.00835, 0.00512]
  #   sigma: 5
  #   eta: [1.0e-9, 1.0e-4, 1.0e-4]
  #   delta_hat0: [2.25e-4, 0.45, 0.23]
  #   saturate_voltage: true
  #   w_bar0: zero_w
  gains: auto
simulation:
  Ts: 1.0e-4
  duration: 10.0
  log_every: 10
  max_current: 200.0
  max_velocity: 20.0
