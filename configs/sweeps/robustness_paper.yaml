# Monte-Carlo robustness of the paper case (configs/two_link_paper.yaml): the redesign and each
# baseline on the same sampled plants (common random numbers: `cross` gives every controller the
# same Latin-hypercube sample). Deviations of the plant from the controller's nominal model, on
# top of the base case's 0.2 kg tip payload and its 10–15 % off-nominal motor values:
#   inertia: ±30 % per link (every inertial parameter of link j scaled by inertia_scale[j]);
#   electrical: ±20 % on L, R and Ke (one factor per quantity, on both motors).
# `rledctl sweep configs/sweeps/robustness_paper.yaml --workers 2` prints, per controller, the
# share of runs that stay bounded (status ok) and that converge (bounded, last-quarter RMS q̃
# < 1e-3 rad, first-second / last-quarter RMS ≥ 5; RMS = max over joints).
name: robustness_paper
base: ../two_link_paper.yaml
sampling: lhs
samples: 300                      # × 4 controllers = 1200 runs: 69 s on 2 workers (compiled,
                                  # ensembles; measured; python: ~13 s a run)
seed: 0
duration: 5.0                     # [s] (last quarter: 3.75–5 s)
backend: compiled                 # one parametric library per controller; ensembles of up to 32 plants per task
fixed:
  plant.inertia_scale: [1.0, 1.0]
axes:
  controller.name: [hybrid, su1995, computed_torque, hybrid_fixed]
  plant.inertia_scale[0]: {low: 0.7, high: 1.3}
  plant.inertia_scale[1]: {low: 0.7, high: 1.3}
  plant.electrical.L_scale: {low: 0.8, high: 1.2}
  plant.electrical.R_scale: {low: 0.8, high: 1.2}
  plant.electrical.Ke_scale: {low: 0.8, high: 1.2}
cross: [controller.name]
