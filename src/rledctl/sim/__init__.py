"""The simulation layer: plant, system wiring, loop semantics, python and compiled backends,
results and figures. Imports from model/, symbolic/ and control/ only.
"""
