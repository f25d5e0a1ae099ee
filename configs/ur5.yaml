# UR5 (6 joints) with the hybrid adaptive/robust controller (eqs. (6)–(20)).
name: ur5
robot: ur5
actuators: ur5_actuators.yaml
plant:
  inertia_scale: 1.1                  # every link 10 % heavier than the nominal model
  payload: {mass: 0.5, frame: tool0}  # 0.5 kg at the flange, unknown to the controller
  electrical: {voltage_limit: 48.0}   # [V] 48 V bus
trajectory:
  type: sinusoid
  offset: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]            # q_reference of load_robot("ur5")
  amplitude: [0.3, 0.2, 0.3, 0.3, 0.3, 0.3]         # [rad]
  frequency: [0.15, 0.2, 0.25, 0.3, 0.35, 0.4]      # [Hz]
initial:
  q_offset: [0.03, -0.03, 0.03, -0.03, 0.03, -0.03] # [rad]
  q_dot: desired
controller:
  name: hybrid
  # gains: auto designs every gain from the nominal model, the actuators and Ts
  # (docs/gain_design.md; `rledctl check configs/ur5.yaml` lists them). The hand-tuned
  # gains this scenario used before (the rule in configs/README.md) were:
  # gains:
  #   kappa: 20
  #   gamma_sq: 400
  #   Gamma: [0.0427, 0.0395, 0.0147, 0.0063, 0.00647, 0.00313]
  #   sigma: 5
  #   eta: [1.0e-9, 1.0e-4, 1.0e-4]
  #   delta_hat0: [2.7e-4, 0.23, 2.9]
  #   saturate_voltage: true
  #   w_bar0: zero_w
  gains: auto
simulation:
  Ts: 1.0e-4
  duration: 10.0
  log_every: 10
  max_current: 200.0
  max_velocity: 20.0
