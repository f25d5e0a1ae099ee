"""The simulation layer: plant, system wiring, loop semantics, python and compiled backends,
scenarios (read and written back), results and figures. Imports from model/, symbolic/ and
control/ only (the logs of identification are :mod:`rledctl.logs`, above it).
"""
