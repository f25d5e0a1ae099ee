# The canonical arm with a realistic drive: a 48 V supply (|u| ≤ 48 V, saturation on), currents
# within ~20 A, Ts = 1e-4 s, a boundary layer instead of sgn. Gains retuned (robots/two_link/README.md):
# γ ≥ max{1, κ} holds here, unlike with the paper's gains.
name: two_link_practical
robot: two_link
actuators: two_link_actuators.yaml
plant:
  payload: {mass: 0.2, frame: tool}
  electrical: {voltage_limit: 48.0}   # [V]
trajectory:
  type: sinusoid
  offset: [0.5, 0.25]
  amplitude: [0.5, 0.4]
  frequency: [0.25, 0.4]
initial:
  q_offset: [0.1, -0.1]
  q_dot: desired
controller:
  name: hybrid
  gains:
    kappa: 5
    gamma_sq: 30                      # γ ≈ 5.48 ≥ κ = 5
    Gamma: 0.5                        # [A/rad]: stiffness γ²Γκ = 75 A/rad
    sigma: 50                         # the soft loop must learn the payload's gravity
    eta: [1.0e-11, 1.0e-6, 1.0e-6]
    delta_hat0: [8.0e-5, 1.0, 5.0]
    boundary_layer: 2.0               # ε [A] ≈ 2·ρTs/(2L)
    saturate_voltage: true
    w_bar0: zero_w
simulation:
  Ts: 1.0e-4
  duration: 20.0
  log_every: 10
  max_current: 1.0e3
  max_velocity: 100.0
