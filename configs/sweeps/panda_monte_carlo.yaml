name: panda_monte_carlo
base: ../panda_uncertain.yaml
uncertainty: from_scenario
duration: 5.0
backend: compiled
