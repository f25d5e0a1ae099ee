"""A real arm's public log end to end: TIAGo's torso and arm, no voltages (mechanics only).

The log is FIGAROH's TIAGo example data (tests/data/real/tiago/README.md: source, license,
what was trimmed): ~100 Hz, jittered stamps, a velocity channel ~0.19 s late, the three wrist
effort channels dead, a prismatic torso, efforts in motor amperes with the drives' own signs.
``load_log`` conditions it (a uniform clock, the lag corrected, the dead channels named),
``identify(..., mechanics_only=True)`` fits the mechanics with the last 20 % held out, and the
held-out end's moving samples are predicted and scored (docs/real_logs.md). The same from the
command line:

    rledctl identify tests/data/real/tiago/dynamic.csv tests/data/real/tiago/tiago.yaml \\
        --mechanics-only --effort 'current*1,1,1,-1,-1,-1,-1,-1' --effort-offset --holdout 0.2 \\
        --out ident

    python examples/real_log.py
"""

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from rledctl import identify, load_actuators, load_scenario
from rledctl.logs.conditioning import effort_white_level
from rledctl.logs.joint_log import EffortSpec
from rledctl.logs.readers import load_log
from rledctl.studies.identify import IdentifySettings
from rledctl.studies.identify_report import write_identification

data = Path(__file__).resolve().parents[1] / "tests" / "data" / "real" / "tiago"
scenario = load_scenario(data / "tiago.yaml")  # the zoo's tiago, its 8 logged joints actuated
robot = scenario.build_robot()
actuators = load_actuators(scenario.base_dir / scenario.spec.actuators, robot)  # K_N0 = N·Kt

start = time.perf_counter()
# the effort is the motor current [A]; FIGAROH's TIAGo example gives arm_3 ... arm_7 the
# opposite sign (its kmotor < 0): declared, or identify refuses arm_3 in one line
effort = EffortSpec("current", (1, 1, 1, -1, -1, -1, -1, -1))
log = load_log(data / "dynamic.csv", robot, actuators, effort=effort, mechanics_only=True)
done = log.info["conditioning"]
clock = done["clock"]
print(f"{log.N} samples at {1 / log.Ts:.0f} Hz over {log.duration:.1f} s, joints {robot.n}")
print(
    f"clock: {clock['method']}, stamps jitter sigma {1e3 * clock['jitter_std_s']:.2f} ms "
    f"(max {1e3 * clock['jitter_max_s']:.2f} ms)"
)
lags = [1e3 * done["velocity_lag_s"][j] for j in robot.joint_names]
print(f"velocity channel lag [ms]: {min(lags):.0f} to {max(lags):.0f}, corrected")
print(f"dead effort channels: {', '.join(log.dead)}")

settings = IdentifySettings(holdout=0.2, effort_offset=True)  # the drives' current offsets fitted
ident = identify(log, robot, actuators, mechanics_only=True, settings=settings)
wall = time.perf_counter() - start
(held,) = ident.holdout
f_q = ident.cutoffs["position"]
# the model-independent floor: the effort's white level above the motion band, carried into
# the parallel filter's band (equivalent noise bandwidth 0.898 x f_q/2 for a 4th-order
# Butterworth applied forward and backward)
floor = np.sqrt(effort_white_level(log, f_q) * 0.898 * 0.5 * f_q)
scale = held.measured_rms
print(f"held-out end: {int(held.moving.sum())} moving samples scored, fit's band {f_q:g} Hz")
for i, j in enumerate(robot.joint_names):
    if j in log.dead:
        print(f"  {j:18s} not scored (dead channel): alpha_ak held at the CAD model")
        continue
    print(
        f"  {j:18s} normalised RMS {held.normalised_rms[i]:.3f} (noise floor "
        f"{floor[i] / scale[i]:.3f})"
    )
print(f"read + identify: {wall:.2f} s")
with tempfile.TemporaryDirectory() as tmp:
    files = write_identification(ident, Path(tmp) / "ident", actuators, scenario=scenario)
    names = sorted(p.name for v in files.values() for p in (v if isinstance(v, list) else [v]))
    print(f"written: {', '.join(names)}")
assert all(math.isfinite(x) for x in held.normalised_rms[:5])
