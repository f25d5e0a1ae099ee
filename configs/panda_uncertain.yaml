# The Panda of configs/panda.yaml (the same arm, motors, trajectory and gains: auto) with a
# declared uncertainty set: what a Monte-Carlo robustness study samples
# (configs/sweeps/panda_monte_carlo.yaml: `uncertainty: from_scenario`). gains: auto designs
# Π, σ and the robust terms for the whole set (docs/gain_design.md).
name: panda_uncertain
robot: panda                          # fingers locked by load_robot("panda")
actuators: panda_actuators.yaml
plant:
  inertia_scale: 1.1
  payload: {mass: 0.5, frame: panda_hand_tcp}
  electrical: {voltage_limit: 48.0}
trajectory:
  type: sinusoid
  offset: [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]   # q_reference
  amplitude: [0.3, 0.25, 0.3, 0.3, 0.3, 0.3, 0.3]
  frequency: [0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45]
initial:
  q_offset: [0.03, -0.03, 0.03, -0.03, 0.03, -0.03, 0.03]
  q_dot: desired
controller:
  name: hybrid
  # gains: auto designs every gain from the nominal model, the actuators and Ts
  # (docs/gain_design.md; `rledctl check configs/panda.yaml` lists them). The hand-tuned
  # gains this scenario used before (the rule in configs/README.md) were:
  # gains:
  #   kappa: 20
  #   gamma_sq: 400
  #   Gamma: [0.0113, 0.0215, 0.0158, 0.0156, 0.00358, 0.00386, 0.00267]
  #   sigma: 5
  #   eta: [1.0e-9, 1.0e-4, 1.0e-4]
  #   delta_hat0: [3.4e-4, 0.34, 2.3]
  #   saturate_voltage: true
  #   w_bar0: zero_w
  gains: auto
simulation:
  Ts: 1.0e-4
  duration: 10.0
  log_every: 10
  max_current: 200.0
  max_velocity: 20.0
uncertainty:
  payload: {mass: [0.1, 3.0], frame: panda_hand}   # [kg] an unknown tool or part in the hand
  inertia_scale: [0.7, 1.3]                        # × each link's inertial parameters
  electrical: {L_scale: [0.8, 1.2], R_scale: [0.8, 1.2], Ke_scale: [0.8, 1.2]}
  measurement: {encoder_counts: 131072, current_noise_std: 0.01}   # 17-bit encoders, 10 mA
  samples: 1000
  seed: 0
