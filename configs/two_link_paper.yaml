# The paper's canonical case (section III) on rledctl's two-link arm, with the paper's gains.
# The arm, motors, trajectory, initial displacement and plant deviation are our choice (the
# model of the paper's reference [16] is not available): robots/two_link/README.md gives every
# number and why the paper's gains work on it.
name: two_link_paper
robot: two_link
actuators: two_link_actuators.yaml
plant:
  payload: {mass: 0.2, frame: tool}   # unknown to the controller: a point mass at the tip
  # electrical: true L, R, Ke are in the actuator file, 10–15 % off the nominal ones there
trajectory:
  type: sinusoid                      # q_d = offset + amplitude·sin(2π·frequency·t)
  offset: [0.5, 0.25]                 # [rad]
  amplitude: [0.5, 0.4]               # [rad]
  frequency: [0.25, 0.4]              # [Hz]
initial:
  q_offset: [0.1, -0.1]               # q(0) − q_d(0) [rad]
  q_dot: desired                      # q̇(0) = q̇_d(0)
controller:
  name: hybrid
  gains:
    kappa: 8
    gamma_sq: 30                      # γ ≈ 5.48 < κ: violates Theorem 1) (rledctl check warns)
    Gamma: 15                         # Γ = 15·I [A/rad]
    sigma: 0.2
    eta: [1.0e-11, 1.0e-6, 1.0e-6]
    delta_hat0: [8.0e-5, 1.0, 5.0]
    projection_margin: 1.0            # Π = α̂(0) ± (100 % + floor) around the nominal model
    w_bar0: zero_w                    # w̄(0) = −γ²q̃(0): w(0) = 0, no filter kick at t = 0
simulation:
  Ts: 1.0e-4                          # [s]; 1e-5 works too (README)
  duration: 20.0                      # [s]
  substeps: 1                         # exponential RK4 steps per Ts (L/R = 1 ms: exact)
  log_every: 10                       # log at 1 ms
  max_current: 1.0e4                  # [A] divergence limit (the paper's gains draw ~500 A at t = 0)
  max_velocity: 100.0                 # [rad/s]
