"""Studies built on simulations: theorem conditions, sampled-data stability, check, compare,
sweeps. Imports from the layers below (model, symbolic, control, sim).
"""
