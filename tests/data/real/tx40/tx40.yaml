# The Staubli TX40 of FIGAROH's example log (README.md beside this file): its URDF
# (figaroh-examples' tx40_mdh_modified.urdf), the six joints actuated, by the log's names.
name: tx40_real_log
robot: tx40.urdf
actuators: tx40_actuators.yaml
trajectory:
  type: sinusoid
  offset: [0.0, -0.5, 1.0, 0.0, 0.5, 0.0]
  amplitude: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
  frequency: [0.2, 0.22, 0.24, 0.26, 0.28, 0.3]
controller: {name: hybrid, gains: auto}
simulation: {Ts: 0.0001, duration: 2.0, log_every: 10}
