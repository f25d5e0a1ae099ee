"""The plant integrator (exponential RK4 with the electromechanics of inertia-coupled joint groups
exact): accurate against a fine-step reference under the same voltages on every zoo scenario and
on arms nobody tuned for, of fourth order, exact for a linear plant; the joint groups."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from rledctl.ops import NUMPY
from rledctl.sim.integrator import (
    ERROR_GROWTH,
    ExponentialRK4,
    choose_joint_groups,
    coupling_error,
    inertia_coupling,
    joint_groups,
)
from rledctl.sim.integrator import I_TOLERANCE as I_TOL
from rledctl.sim.integrator import Q_TOLERANCE as Q_TOL
from rledctl.sim.scenario import load_scenario, scenario_for
from rledctl.studies.accuracy import IntegrationReplay, integration_error
from rledctl.studies.sizing import init_robot

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize(
    "name",
    # make test: the paper case, ur5 and z1 (the zoo's strongest couplings, 0.52 and 0.68);
    # the slow set: the rest of the zoo
    [
        *("two_link_paper", "ur5", "z1"),
        *(pytest.param(n, marks=pytest.mark.slow) for n in ("panda", "kinova", "double_pendulum")),
    ],
)
def test_one_step_per_sample_meets_the_accuracy_bound(name):
    """Max error over the first 0.1 s (the start-up transient, where it peaks), vs RK4 at Ts/16.

    Measured (one step per sample, the groups chosen from the tolerance): 1.7e-14 … 1.9e-11 rad
    and 3.6e-10 … 1.5e-8 A (ur5; the paper case, without voltage limits: c ≥ 0.2, both joints
    together, 3.6e-9 A). Each joint alone: up to
    2.8e-7 A (z1; ur5 2.5e-7 A); two classical RK4 steps (the scheme before): up to 1.6e-5 A.
    """
    scenario = load_scenario(CONFIGS / f"{name}.yaml")
    # z1 simulates its URDF's Coulomb friction, whose switching where q̇ crosses 0 no fixed
    # step resolves (docs/friction.md; check judges the integrator without it, as here)
    setup = scenario.without_urdf_friction().build()
    err = integration_error(setup, duration=0.1, reference_substeps=16)
    assert err["substeps"] == 1
    assert err["q"] < Q_TOL, f"{name}: max|Δq| = {err['q']:.3e} rad"
    assert err["I"] < I_TOL, f"{name}: max|ΔI| = {err['I']:.3e} A"


def test_coupling_the_joints_is_what_makes_it_accurate():
    """UR5: shoulder-lift and elbow are coupled at c = 0.52; integrated per joint the current
    error is 17× larger (measured 2.5e-7 vs 1.5e-8 A), every joint together 1000× smaller."""
    setup = load_scenario(CONFIGS / "ur5.yaml").build()
    n = setup.plant.n
    alone = tuple((i,) for i in range(n))
    replay = IntegrationReplay(setup, duration=0.05, reference_substeps=16)
    grouped = replay.error()
    per_joint = replay.error(groups=alone)
    together = replay.error(groups=(tuple(range(n)),))
    assert grouped["joint_groups"] == [[0], [1, 2, 3], [4], [5]]
    assert per_joint["I"] > 5.0 * grouped["I"] > 50.0 * together["I"]


def test_the_integrator_is_fourth_order():
    setup = load_scenario(CONFIGS / "ur5.yaml").build()
    replay = IntegrationReplay(setup, duration=0.02, reference_substeps=32)
    one, two = replay.error(substeps=1), replay.error(substeps=2)
    for key in ("q", "I"):
        assert one[key] / two[key] > 10.0, f"{key}: {one[key]:.3e} → {two[key]:.3e} (h halved)"


def test_a_linear_plant_is_integrated_exactly():
    """N = 0: one sample of the scheme is x(h) = e^{hA}x0 + hφ1(hA)(0, 0, u/L), to round-off,
    with two joints coupled through M̂ and one alone."""
    n, Ts = 3, 1e-3
    M = np.array([[2.0, 0.6, 0.0], [0.6, 1.0, 0.0], [0.0, 0.0, 0.5]])
    KN, Ke, R, L = [30.0, 12.0, 5.0], [30.0, 12.0, 5.0], [0.8, 1.2, 2.0], [1e-3, 2e-3, 1e-3]
    integrator = ExponentialRK4(n, joint_groups(M))
    assert integrator.groups == ((0, 1), (2,))
    A = integrator.linear_part(M, KN, Ke, R, L)
    c = integrator.coefficients(A, L, Ts)
    x0 = np.array([0.1, -0.2, 0.3, 1.0, 0.5, -1.0, 3.0, -2.0, 1.0])
    u = np.array([4.0, -3.0, 2.0])
    x1 = integrator.step(NUMPY, lambda x: np.zeros(n), x0, u, c)
    big = np.zeros((3 * n + 1, 3 * n + 1))
    big[: 3 * n, : 3 * n] = A
    big[2 * n : 3 * n, 3 * n] = u / np.asarray(L)
    exact = (expm(Ts * big) @ np.append(x0, 1.0))[: 3 * n]
    np.testing.assert_allclose(x1, exact, rtol=1e-12, atol=1e-14)
    # the coupled block of A is the inverse of M's block times K_N; nothing across groups
    np.testing.assert_allclose(
        A[n : n + 2, 2 * n : 2 * n + 2], np.linalg.solve(M[:2, :2], np.diag(KN[:2]))
    )
    assert A[n + 2, 2 * n] == A[n, 2 * n + 2] == 0.0


def test_the_symbolic_step_is_the_numeric_one():
    """The same coefficients traced with CasADi (sparse SX: only the groups' nonzeros) give the
    NumPy step's numbers."""
    import casadi as ca

    from rledctl.ops import CASADI

    n = 3
    M = np.array([[2.0, 0.6, 0.0], [0.6, 1.0, 0.0], [0.0, 0.0, 0.5]])
    L = [1e-3, 2e-3, 1e-3]
    integrator = ExponentialRK4(n, ((0, 1), (2,)))
    c = integrator.coefficients(integrator.linear_part(M, 1.0, 1.0, 1.0, L), L, 1e-3)

    def N(x):
        return (
            ca.sin(x[:n]) * x[n : 2 * n] if isinstance(x, ca.SX) else np.sin(x[:n]) * x[n : 2 * n]
        )

    xs, us = ca.SX.sym("x", 3 * n), ca.SX.sym("u", n)
    cs = {k: ca.SX.sym(k, v.size) for k, v in c.items()}
    out = integrator.step(CASADI, N, xs, us, cs)
    f = ca.Function("f", [xs, us, *cs.values()], [out])
    x0, u = np.linspace(-1.0, 1.0, 3 * n), np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(
        np.asarray(f(x0, u, *c.values())).ravel(),
        integrator.step(NUMPY, N, x0, u, c),
        rtol=1e-14,
        atol=1e-15,
    )
    for k in ("E1", "Q", "P"):  # the sparse coefficients have the groups' entries only
        assert c[k].size == {"E1": 6 * (4 + 1), "Q": 3 * (4 + 1), "P": 4 + 1}[k]


def test_joint_groups():
    M = np.diag([1.0, 2.0, 3.0, 4.0])
    M[0, 2] = M[2, 0] = 0.9  # couples 0 and 2 strongly (c = 0.52)
    M[1, 3] = M[3, 1] = 0.1  # 1 and 3 weakly (c = 0.035)
    c = inertia_coupling(M)
    np.testing.assert_allclose(np.diag(c), 1.0)
    assert c[0, 2] == pytest.approx(0.52, abs=0.01) and c[1, 3] < 0.05
    assert joint_groups(M) == ((0, 2), (1,), (3,))
    assert joint_groups(M, 0.03) == ((0, 2), (1, 3))
    assert joint_groups(M, 0.0) == ((0, 1, 2, 3),)
    assert joint_groups(M, 1.5) == ((0,), (1,), (2,), (3,))
    # a joint scaling (another gear ratio) leaves the coupling as it is
    S = np.diag([1.0, 10.0, 0.1, 3.0])
    np.testing.assert_allclose(inertia_coupling(S @ M @ S), c, rtol=1e-12)
    with pytest.raises(ValueError, match="partition"):
        ExponentialRK4(3, ((0, 1),))


@pytest.mark.slow
@pytest.mark.parametrize(
    "robot", ["ur3", "ur10", "xarm7", "bravo7_no_ee", "double_pendulum_continuous", "asr_twodof"]
)
def test_arms_nobody_tuned_for_meet_the_bound(robot, tmp_path):
    """The zoo arms without a scenario of ours, with `rledctl init`'s motors and gains: auto;
    the URDF's friction dropped (xarm7's Coulomb c = 1 N·m at ε_f = 1e-3 rad/s is beyond one
    step per sample at Ts = 1e-4 s: measured 9.0e-5 A; `rledctl check` says so)."""
    res = init_robot(robot, tmp_path / "init", voltage=48.0)
    setup = scenario_for(robot, res["actuators"]).without_urdf_friction().build()
    err = integration_error(setup, duration=0.1, reference_substeps=16)
    assert err["q"] < Q_TOL, f"{robot}: max|Δq| = {err['q']:.3e} rad ({err['joint_groups']})"
    assert err["I"] < I_TOL, f"{robot}: max|ΔI| = {err['I']:.3e} A ({err['joint_groups']})"


def test_check_names_the_substeps_a_coarser_sample_needs():
    """UR5 at Ts = 1 ms: all six joints in one group (chosen), yet one step per sample misses
    the tolerance over the start-up (measured 1.4e-6 A), two meet it (8.6e-8 A); at
    Ts = 0.4 ms the one group suffices (1.1e-8 A) and at the shipped 0.1 ms it passes too."""
    from rledctl.studies.accuracy import accuracy_probe
    from rledctl.studies.check import _accuracy_finding

    scenario = load_scenario(CONFIGS / "ur5.yaml")
    coarse = scenario.with_updates(simulation={"Ts": 1e-3, "duration": 0.3}).build()
    assert coarse.integrator.groups == (tuple(range(6)),)
    finding = _accuracy_finding(coarse)  # the check's item: accuracy_probe's numbers
    probe = finding.details
    assert not probe["within"] and probe["error"]["I"] > I_TOL
    assert probe["suggested_substeps"] == 2 and probe["suggested_error"]["I"] < I_TOL
    assert finding.level == "warn" and "simulation.substeps: 2" in finding.message
    medium = scenario.with_updates(simulation={"Ts": 4e-4, "duration": 0.3}).build()
    assert accuracy_probe(medium)["within"]
    shipped = scenario.with_updates(simulation={"duration": 0.05}).build()
    assert _accuracy_finding(shipped).level == "pass"


def test_plants_of_a_robustness_sweep_share_the_step_structure():
    """The groups come from the nominal model (D0 + J0 at q0): plants ±30 % heavier, with a
    payload, keep them — one generated step, one ensemble — while e^{hA} is each plant's."""
    from rledctl.sim.ensemble import structure_key

    scenario = load_scenario(CONFIGS / "ur5.yaml")
    setups = [
        scenario.with_updates(
            plant={"inertia_scale": scale, "payload": {"mass": mass, "frame": "tool0"}}
        ).build()
        for scale, mass in ((0.7, 0.1), (1.3, 2.0))
    ]
    assert setups[0].integrator == setups[1].integrator
    assert structure_key(setups[0]) == structure_key(setups[1])
    c0, c1 = (s.parameter_values()["integrator"] for s in setups)
    assert not np.allclose(c0["P"], c1["P"])  # the true plants' q̈ per ampere differ


def test_the_groups_are_chosen_from_the_tolerance():
    """The coarsest grouping whose linear one-sample error meets the tolerance: ur5 couples
    shoulder-lift, elbow and wrist 1; with 10× faster electrics (L/R 0.17 ms, Ts = 0.1 ms)
    every joint goes into one group; a fixed coupling_threshold overrides the choice."""
    scenario = load_scenario(CONFIGS / "ur5.yaml")
    setup = scenario.build()
    a, n = setup.actuators, setup.plant.n
    M = setup.nominal_inertia(setup.q0)
    motors = (a.KN0, a.Ke0, a.R0, a.L0, a.voltage_limit)
    assert (
        choose_joint_groups(M, *motors, 1e-4)
        == setup.integrator.groups
        == ((0,), (1, 2, 3), (4,), (5,))
    )
    per_joint = tuple((i,) for i in range(n))
    q_err, I_err = coupling_error(per_joint, M, *motors, 1e-4)
    assert ERROR_GROWTH * I_err > I_TOL  # each joint alone: estimated too coarse ...
    measured = integration_error(setup, duration=0.05, reference_substeps=16, groups=per_joint)
    assert measured["I"] > I_TOL  # ... and measured so (2.5e-7 A)
    assert 0.1 < measured["I"] / I_err < ERROR_GROWTH  # the estimate's growth factor holds
    fast = (a.KN0, a.Ke0, a.R0, a.L0 / 10.0, a.voltage_limit)
    assert len(choose_joint_groups(M, *fast, 1e-4)) < len(setup.integrator.groups)
    fixed = scenario.with_updates(simulation={"coupling_threshold": 2.0}).build()
    assert fixed.integrator.groups == per_joint


def test_simulate_warns_when_the_plant_step_misses_its_tolerance(capsys, tmp_path):
    """`rledctl simulate` runs the start-up probe with its quick check: one stderr line naming
    the substeps (ur5 at Ts = 1 ms), none for the shipped scenario."""
    from rledctl.cli.main import main

    base = ["simulate", str(CONFIGS / "ur5.yaml"), "--duration", "0.3"]
    base += ["--no-figures", "--json"]
    assert main([*base, "--ts", "1e-3", "--out", str(tmp_path / "coarse")]) == 0
    err = capsys.readouterr().err
    assert "set simulation.substeps: 2" in err and re.search(r"max\|ΔI\| = 1\.\de-06 A", err), err
    assert main([*base, "--out", str(tmp_path / "shipped")]) == 0
    assert "plant integration" not in capsys.readouterr().err
