"""Any arm from its URDF and an actuator file: ``scenario_for``, checked, then simulated.

``scenario_for`` is ``rledctl simulate ROBOT ACTUATORS`` in Python: the redesigned law with
``gains: auto`` (designed from the nominal model, the motors and Ts; docs/gain_design.md), a
sinusoid of 0.2 rad about the reference posture, q(0) 0.02 rad off it, Ts = 1e-4 s. Each
section given replaces the default one. The URDF here is example-robot-data's UR5 (a file
like any other: put your own arm's path there); the actuator file is rledctl's for the UR5
(one DC motor per actuated joint: ``configs/ur5_actuators.yaml``; ``rledctl init ARM`` sizes
one for an arm that has none).

    python examples/any_arm.py [path/to/arm.urdf path/to/actuators.yaml]
"""

import sys
from pathlib import Path

from example_robot_data.robots_loader import UR5Loader, getModelPath

from rledctl import canonical_scenario_path, load_robot, scenario_for, simulate

if len(sys.argv) == 3:
    urdf, actuators = Path(sys.argv[1]), Path(sys.argv[2])
else:
    loader = UR5Loader
    urdf = Path(getModelPath(loader.path)) / loader.path / loader.urdf_subpath
    urdf = urdf / loader.urdf_filename
    actuators = canonical_scenario_path().parent / "ur5_actuators.yaml"

robot = load_robot(urdf)  # the URDF's checks, then Pinocchio; grippers locked
print(f"{urdf.name}: {robot.n} actuated joints {', '.join(robot.joint_names)}")

scenario = scenario_for(urdf, actuators, simulation={"Ts": 1e-4, "duration": 0.5})
setup = scenario.build()  # the regressor, the gains, the plant: what simulate runs
gains = setup.controller.gains
print(
    f"gains: auto -> kappa {gains.kappa:.3g}, gamma^2 {gains.gamma_sq:.3g}, sigma {gains.sigma:.3g}"
)

result = simulate(setup, progress=False)
m = result.metrics
print(f"status {m['status']}; max |q~| {max(m['max_abs_q_tilde']):.2e} rad (worst joint)")
print(f"RMS q~ over the last quarter: {max(m['rms_q_tilde_last_quarter']):.2e} rad (worst joint)")
