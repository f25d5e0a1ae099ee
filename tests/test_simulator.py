"""The stepping API over the compiled loop (issue 33): ``Simulator.initialize()`` /
``advance_to(t)`` / state get and set / a monitor; pieces bit-identical to one run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rledctl.errors import ConfigError
from rledctl.sim.compiled import Simulator, compile_loop, run_compiled
from rledctl.sim.scenario import load_scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
KEYS = ("t", "q", "q_des", "I", "u", "I_des", "alpha_hat", "delta_hat")


@pytest.fixture(scope="module")
def noisy():
    """The practical two-link case with encoders, current noise (the noise stream crosses
    the pieces) and log_every 7 (pieces end off the log grid), 0.6 s."""
    sc = load_scenario(CONFIGS / "two_link_practical.yaml").with_updates(
        simulation={"duration": 0.6, "log_every": 7},
        measurement={"encoder_counts": 65536, "current_noise_std": 0.02, "seed": 3},
    )
    setup = sc.build()
    return setup, compile_loop(setup)


def _same(a, b):
    for key in KEYS:
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    for name, value in b.law_signals.items():
        np.testing.assert_array_equal(a.law_signals[name], value, err_msg=name)
    drop = ("wall_time_s",)
    assert {k: v for k, v in a.metrics.items() if k not in drop} == {
        k: v for k, v in b.metrics.items() if k not in drop
    }
    assert a.info["peak_abs_I"] == b.info["peak_abs_I"]


def test_ten_pieces_are_one_run_bit_for_bit(noisy):
    setup, runner = noisy
    whole = run_compiled(setup, runner=runner, progress=False)
    sim = Simulator(setup, runner)
    cuts = np.sort(np.random.default_rng(0).uniform(0.0, 0.6, 9))
    for t in [*cuts, 0.6]:
        status = sim.advance_to(float(t))
        assert sim.time == pytest.approx(round(t / setup.settings.Ts) * setup.settings.Ts)
    assert status == "ok" and sim.finished
    _same(sim.result(), whole)
    # and again after initialize(): the same run
    sim.initialize()
    assert sim.advance_to(0.6) == "ok"
    _same(sim.result(), whole)


def test_a_disturbance_changes_only_what_follows(noisy):
    setup, runner = noisy
    whole = run_compiled(setup, runner=runner, progress=False)
    sim = Simulator(setup, runner)
    sim.advance_to(0.3)
    x = sim.x
    n = setup.robot.n
    x[n : 2 * n] += 0.5  # a velocity kick [rad/s] at t = 0.3 s
    sim.x = x
    sim.advance_to(0.6)
    kicked = sim.result()
    before = whole.t < 0.3 - 1e-12
    np.testing.assert_array_equal(kicked.q[before], whole.q[before])
    after = whole.t > 0.3 + 1e-12
    assert np.max(np.abs(kicked.q[after] - whole.q[after])) > 1e-4
    with pytest.raises(ConfigError, match="expected 6 finite numbers"):
        sim.x = np.zeros(5)


def test_a_monitor_stops_the_run_with_its_status(noisy):
    setup, runner = noisy

    def monitor(sim):
        return "stopped: |q̃| small" if sim.time >= 0.25 else None

    sim = Simulator(setup, runner, monitor=monitor)
    assert sim.advance_to(0.6) == "stopped: |q̃| small"
    res = sim.result()
    assert res.info["status"] == "stopped: |q̃| small" and 0.25 <= res.t[-1] < 0.6
    assert sim.advance_to(0.6) == "stopped: |q̃| small"  # a finished run stays finished
    again = Simulator(setup, runner)
    again.advance_to(0.2)
    with pytest.raises(ConfigError, match="no going back"):
        again.advance_to(0.1)


# --------------------------------------------------------------------------- the batch API


@pytest.mark.parametrize(("config", "duration"), [("two_link_paper", 0.3), ("ur5", 0.1)])
def test_rollout_of_gain_vectors_is_each_gains_own_run(config, duration):
    """An optimiser's gain vectors through ``rollout`` (one build; the paper case in lanes,
    the UR5 mapped) give each vector's own run bit for bit, and the initial states too."""
    from rledctl.control.gains import HybridGains
    from rledctl.sim.ensemble import law_parameters_for, rollout

    setup = (
        load_scenario(CONFIGS / f"{config}.yaml")
        .with_updates(simulation={"duration": duration})
        .build()
    )
    g = setup.controller.gains.to_dict()
    g["gamma_sq"] = setup.controller.gains.gamma_sq
    base = {k: v for k, v in g.items() if v is not None and k != "gamma"}
    rng = np.random.default_rng(4)
    gains = [{**base, "sigma": float(base["sigma"]) * f} for f in rng.uniform(0.3, 3.0, 5)]
    gains[1]["kappa"] = 0.7 * float(base["kappa"])
    x0 = np.tile(setup.x0(), (5, 1))
    x0[3, 0] += 0.02
    results = rollout(setup, [law_parameters_for(setup, gi) for gi in gains], x0=x0)
    assert len(results) == 5
    from rledctl.control.registry import build_law

    ctx = setup.law_context()
    for j, gi in enumerate(gains):
        law = build_law(setup.controller.name, gi, ctx)
        assert isinstance(law.gains, HybridGains)
        alone = setup.with_changes(controller=law, q0=x0[j][: setup.robot.n])
        own = run_compiled(alone, progress=False, parametric_plant=True)
        _same(results[j], own)
    with pytest.raises(ConfigError, match="'sigmaa' is not a parameter of"):
        rollout(setup, [{"sigmaa": 1.0}])
    with pytest.raises(ConfigError, match="different N"):
        rollout(setup, [{}, {}], x0=x0)
