"""Identification from a log: the motors' L, R, Ke and the arm's α_ak, from a simulated run.

A simulated arm stands in for a real one: its plant differs from the actuator file's nominal
values (heavier links, a payload, motors 10-20 % off) and its sensors quantise q and add
current noise. Its run under a multisine excitation is turned into the log a real arm would
record (``log_from_result``: t, q, I, u at every sample), and ``identify`` estimates from it
what the controller needs (docs/identification.md; notebooks/04_identify.ipynb goes further:
a validation log, the identified scenario written and run). ``rledctl identify LOG SCENARIO``
is the same from the command line, for logs in CSV or ROS 2 bags.

    python examples/identify.py
"""

import tempfile
from pathlib import Path

import numpy as np
import yaml

from rledctl import (
    canonical_scenario_path,
    identify,
    load_actuators,
    load_scenario,
    log_from_result,
    simulate,
)

configs = canonical_scenario_path().parent
duration = 2.0

# the excitation: five harmonics per joint, random phases, ramped in and out [rad]
rng = np.random.default_rng(1)
t = np.arange(0.0, duration + 1e-9, 0.01)
ramp = np.clip(np.minimum(t, duration - t) / 0.4, 0, 1)
k = np.arange(1, 6)
columns = []
for i, (offset, amplitude) in enumerate([(0.5, 0.8), (0.25, 0.7)]):
    a, phase = rng.uniform(0.5, 1.0, 5) / k, rng.uniform(0, 2 * np.pi, 5)
    x = (a * np.sin(2 * np.pi * 0.4 * (1 + 0.13 * i) * np.outer(t, k) + phase)).sum(axis=1)
    columns.append(offset + amplitude * ramp**2 * (3 - 2 * ramp) * x / np.abs(x).max())

with tempfile.TemporaryDirectory() as tmp:
    tmp = Path(tmp)
    np.savetxt(
        tmp / "excite.csv",
        np.column_stack([t, *columns]),
        delimiter=",",
        header="t,q1,q2",
        comments="",
    )
    scenario = {
        "name": "excite",
        "robot": "two_link",
        "actuators": str(configs / "two_link_actuators.yaml"),
        "plant": {  # what the controller does not know
            "inertia_scale": [1.3, 0.7],
            "payload": {"mass": 1.5, "frame": "tool", "offset": [0.05, 0.0, 0.0]},
            "electrical": {"L_scale": [1.2, 0.8], "R_scale": [0.8, 1.2], "Ke_scale": [1.1, 0.9]},
        },
        "trajectory": {"type": "csv", "path": "excite.csv"},
        "initial": {"q_offset": 0.0, "q_dot": "desired"},
        "controller": {"name": "hybrid", "gains": "auto"},
        "simulation": {"Ts": 1e-4, "duration": duration, "log_every": 1},  # every sample
        "measurement": {"encoder_counts": 131072, "current_noise_std": 0.01, "seed": 1},
    }
    (tmp / "excite.yaml").write_text(yaml.safe_dump(scenario, sort_keys=False))
    excite = load_scenario(tmp / "excite.yaml")
    setup = excite.build()
    result = simulate(setup, progress=False)

log = log_from_result(result, setup.measurement, setup.robot.joint_types)
print(f"log: {log.N} samples at {1 / log.Ts:.0f} Hz, joints {', '.join(log.joint_names)}")

actuators = load_actuators(configs / "two_link_actuators.yaml", setup.robot)  # the file's
ident = identify(log, setup.robot, actuators, regressor=setup.regressor)
truth = setup.plant.actuators
for name in ("L", "R", "Ke"):
    estimate, true, nominal = getattr(ident, name), getattr(truth, name), getattr(truth, name + "0")
    print(
        f"{name:2s} relative error of the estimate {np.abs(estimate / true - 1).max():.1e}"
        f" (of the nominal value {np.abs(nominal / true - 1).max():.1e})"
    )
alpha_true = setup.regressor.alpha_ak(setup.plant.model, truth)
alpha_nominal = setup.regressor.alpha_ak(setup.robot, actuators.nominal())
err, err_nominal = (np.abs(a - alpha_true).max() for a in (ident.alpha_ak, alpha_nominal))
print(f"alpha_ak: max error of the estimate {err:.1e} (of the nominal model's {err_nominal:.1e})")
