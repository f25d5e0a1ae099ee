"""The zoo scenarios (configs/<robot>.yaml): one hybrid controller, eqs. (6)–(20), on five arms.

Each scenario is run shortened to SHORT_DURATION and at its full 10 s (a few seconds in all
on the compiled backend; ~70 s and several minutes on the python one). Asserted per robot
(bounds stated in the scenario's comments and in configs/README.md, measured values there too):

- status ok and α̂ ∈ Π throughout;
- last-quarter RMS of |q̃| below the robot's bound, on every joint;
- first-second RMS / last-quarter RMS ≥ MIN_RATIO on every joint;
- |u| within the voltage limit (saturate_voltage is on in every zoo scenario).

Always on the compiled backend, as generated C: if it breaks (or silently falls back to
CasADi's VM) these tests fail; the backends' agreement is tests/test_compiled.py's business.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs"

SHORT_DURATION = 3.0  # [s] simulated, fast tests
MIN_RATIO = 5.0  # first-second RMS / last-quarter RMS at SHORT_DURATION, per joint
MIN_RATIO_FULL = 10.0  # the same at the full 10 s (slow tests)

#: Last-quarter RMS bound per joint [rad]: (at SHORT_DURATION, at the full duration).
#: Measured maxima over the joints (python backend) are in configs/README.md; each bound
#: leaves ≥ 2.5× margin.
BOUNDS = {
    "ur5": (1.5e-3, 2.0e-3),
    "panda": (1.5e-3, 2.0e-3),
    "z1": (3.0e-3, 3.0e-3),
    "kinova": (2.0e-3, 2.0e-3),
    "double_pendulum": (5.0e-4, 2.0e-4),
}


def _run(robot: str, duration: float | None):
    scenario = load_scenario(CONFIGS / f"{robot}.yaml")
    if duration is not None:
        scenario = scenario.with_updates(simulation={"duration": duration})
    setup_limit = scenario.build().actuators.voltage_limit
    res = simulate(scenario, backend="compiled", progress=False)
    assert res.info["compiled_code"], f"{robot}: the compiled backend ran in CasADi's VM"
    return res, setup_limit, "compiled"


def _check(robot: str, duration: float | None, bound: float, min_ratio: float) -> None:
    res, u_max, backend = _run(robot, duration)
    m = res.metrics
    where = f"{robot} ({backend}, {duration or 'full'} s)"
    assert m["status"] == "ok", f"{where}: status {m['status']}"
    assert m["alpha_in_Pi"], f"{where}: alpha_hat left Pi"
    first = np.asarray(m["rms_q_tilde_first_second"])
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert np.all(np.isfinite(last)), f"{where}: non-finite errors"
    assert np.all(last < bound), f"{where}: last-quarter RMS {last} ≥ {bound}"
    ratio = first / last
    assert np.all(ratio >= min_ratio), f"{where}: first-second/last-quarter ratio {ratio}"
    assert np.all(np.asarray(m["max_abs_u"]) <= u_max * (1 + 1e-9)), f"{where}: |u| > limit"


@pytest.mark.parametrize("robot", list(BOUNDS))
def test_zoo_scenario_converges_short(robot: str) -> None:
    _check(robot, SHORT_DURATION, BOUNDS[robot][0], MIN_RATIO)


@pytest.mark.parametrize("robot", list(BOUNDS))
def test_zoo_scenario_converges_full(robot: str) -> None:
    _check(robot, None, BOUNDS[robot][1], MIN_RATIO_FULL)
