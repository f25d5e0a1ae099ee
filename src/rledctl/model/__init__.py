"""The model layer: what an arm is (robot, actuators) and what it should do (trajectory).

Imports only from :mod:`rledctl.errors` and :mod:`rledctl.yamlio`.
"""
