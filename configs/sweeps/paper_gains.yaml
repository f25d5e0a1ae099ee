# A small grid over the redesign's gains on the paper case (section III: the gains "must be
# chosen using iterative simulations", trading the response against the control effort).
# κ and γ² of eqs. (6)–(10) and Γ of eq. (6); the rest as in configs/two_link_paper.yaml.
# 3 × 3 × 3 = 27 runs of 5 s. Non-dominated points of RMS q̃ (last quarter) vs peak |u| are
# printed and ringed in pareto.png.
name: paper_gains
base: ../two_link_paper.yaml
sampling: grid
duration: 5.0
backend: python
axes:
  controller.gains.kappa: [4, 8, 12]
  controller.gains.gamma_sq: [10, 30, 90]
  controller.gains.Gamma: [5, 15, 45]
