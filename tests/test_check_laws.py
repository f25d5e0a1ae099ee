"""`rledctl check` analyses every law (issue 31): the sampled-data stability from the law's
exact CasADi trace (studies/stability.py ``linearize``), "not analysed" where it cannot be, and
the quick check before ``simulate`` is the check's own answer.

Before: every law other than hybrid/hybrid_fixed got one PASS, ``hybrid_analysis … do not
apply`` (a user's gravity-P law checked "ok: 8 pass" whatever its gain), su1995 was not
analysed, and ``simulate``'s quick check called a 1 V supply's sag "check predicts divergence".
The oracle of the Jacobian is independent of the trace: central differences of the NumPy loop
sample (Pinocchio's ABA, the python backend's arithmetic) at the equilibrium ``linearize`` found.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from rledctl.ops import NUMPY
from rledctl.sim.loop import closed_loop_sample, loop_accumulators
from rledctl.sim.scenario import load_scenario
from rledctl.studies.check import check_scenario, divergence_findings, holding_warning, quick_check
from rledctl.studies.stability import linearize

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

#: A user's velocity-free law: P on q̃ plus the nominal gravity, u = R0 I_d (no current loop).
GRAVITY_P = """
import numpy as np
from rledctl.control import Law, register_law


class GravityP(Law):
    name = "{name}"
    inputs = ("q", "I")

    def __init__(self, ctx, Kp=300.0, drift=0.0):
        super().__init__(ctx.robot.n, ctx.Ts)
        self.trajectory, self.gravity = ctx.trajectory, ctx.gravity
        self.Kp, self.KN0, self.R0 = float(Kp), ctx.nominal.KN, ctx.nominal.R
        self.drift = float(drift)

    def initial_state(self):
        return {{"clock": np.zeros(1)}}

    def parameters(self):
        return {{"Kp": np.array([self.Kp]), "KN0": self.KN0, "R0": self.R0,
                "drift": np.array([self.drift])}}

    def update(self, ops, x, y, r, p, first):
        q = y["q"]
        I_d = (p["Kp"] * (r["q_d"] - q) + ops.call(self.gravity, q)) / p["KN0"]
        return p["R0"] * I_d, {{"I_d": I_d}}, {{"clock": x["clock"] + p["drift"]}}


register_law("{name}", lambda gains, ctx: GravityP(ctx, **gains))
"""


def _scenario(tmp_path: Path, name: str, gains: dict, duration: float = 1.0):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "laws.py").write_text(textwrap.dedent(GRAVITY_P.format(name=name)))
    data = yaml.safe_load((CONFIGS / "two_link_practical.yaml").read_text())
    data["actuators"] = str(CONFIGS / data["actuators"])
    data["controller"] = {"plugin": "laws.py", "name": name, "gains": gains}
    data["simulation"].update(duration=duration)
    data["name"] = name
    path = folder / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_scenario(path)


def _numpy_jacobian(setup, point) -> np.ndarray:
    """Central differences of the python backend's sample (NumPy, Pinocchio ABA) in the
    plant's x and the law's state, about ``point.state``, the reference frozen at q*."""
    from rledctl.studies.stability import without_coulomb

    setup = without_coulomb(setup)
    n, law = setup.robot.n, setup.controller
    values = setup.parameter_values()
    p = {k: values[k] for k in ("loop", "law", "plant")}
    p["integrator"] = setup.integrator.matrices(NUMPY, values["integrator"])
    rhs = setup.plant.residual_function(p["integrator"]["P"])
    z = np.zeros(n)
    r = {"t": point.t, "q_d": point.q_star, "qd_dot": z, "qd_ddot": z, "qd_dddot": z}
    fields = list(law.initial_state())

    def step(s: np.ndarray) -> np.ndarray:
        x_law, i = {}, 3 * n
        for k in fields:
            m = np.size(law.initial_state()[k])
            x_law[k], i = s[i : i + m], i + m
        X = {"x": s[: 3 * n], "first": 0.0, **loop_accumulators(n), "divergence": 0.0}
        X["law"] = x_law
        X_next, _ = closed_loop_sample(NUMPY, law, X, r, z, p, rhs, setup.integrator)
        return np.concatenate([X_next["x"]] + [np.ravel(X_next["law"][k]) for k in fields])

    s0 = point.state
    jac = np.empty((s0.size, s0.size))
    for j in range(s0.size):
        d = 1e-6 * max(1.0, abs(s0[j]))
        sp, sm = s0.copy(), s0.copy()
        sp[j] += d
        sm[j] -= d
        jac[:, j] = (step(sp) - step(sm)) / (2 * d)
    return jac


def test_a_users_law_is_linearised_from_its_trace_and_the_numpy_loop_agrees(tmp_path):
    """The gravity-P law at Kp = 300: an equilibrium at q = q* (its gravity is the nominal
    one, the plant's is heavier: a static error), the exact Jacobian equal to the NumPy
    loop's central differences, and eigenvalues inside the unit circle."""
    setup = _scenario(tmp_path, "gravity_p", {"Kp": 300.0}).build()
    (point,) = linearize(setup, [0.5])
    assert point.analysed, point.reason
    assert point.residual < 1e-7  # max|F(x*) − x*|, I* ~ 10 A
    jac = _numpy_jacobian(setup, point)
    err = np.max(np.abs(point.J0 - jac)) / np.max(np.abs(jac))
    assert err < 1e-6, err
    z_exact = np.sort(np.abs(np.linalg.eigvals(point.J0)))
    z_numpy = np.sort(np.abs(np.linalg.eigvals(jac)))
    assert np.max(np.abs(z_exact - z_numpy)) < 1e-6
    assert point.eigenvalues()["max_abs_z"] < 1.0


def test_a_users_law_no_longer_checks_all_pass(tmp_path):
    """Before: "ok: 8 pass" with ``hybrid_analysis … do not apply``. Now the redesign's own
    conditions say "not analysed" (warn) and the law's loop is analysed: Kp = 300 stable,
    with its static error reported; Kp = 3e5 unstable (the sampled loop has no margin for it;
    nothing bounds it) → fail, and the run diverges."""
    from rledctl.sim.run import simulate

    report = check_scenario(_scenario(tmp_path, "gp_ok", {"Kp": 300.0}), points=2)
    assert report.counts()["warn"] >= 1 and report.counts()["fail"] == 0, report.format()
    assert report.finding("hybrid_analysis").message.startswith("not analysed")
    f = report.finding("stability_electrics")
    assert f.level == "pass" and f.value < 1.0, f.message
    assert np.max(f.details["static_error"]) > 1e-4, f.details  # nominal ≠ true gravity

    unstable = _scenario(tmp_path, "gp_high", {"Kp": 3e5}, duration=0.5)
    report = check_scenario(unstable, points=2)
    f = report.finding("stability_electrics")
    assert f.level == "fail" and f.value > 1.0 and "diverges" in f.message, f.message
    assert not report.ok
    result = simulate(unstable, backend="compiled", progress=False)
    assert result.info["status"] == "diverged", result.metrics


def test_a_law_without_equilibrium_is_not_analysed(tmp_path):
    """A state that integrates a constant (``clock += drift``) has no fixed point: "not
    analysed", a warning, never a pass or a prediction."""
    sc = _scenario(tmp_path, "gp_drift", {"Kp": 300.0, "drift": 1e-3})
    f = check_scenario(sc, points=2).finding("stability_electrics")
    assert f.level == "warn" and f.message.startswith("not analysed: no equilibrium"), f.message


@pytest.mark.parametrize("law", ["su1995", "computed_torque"])
def test_every_built_in_law_gets_a_stability_verdict(law):
    """su1995 gets the redesign's models (a) and (b) (its relay, Π, δ̂ as the redesign's);
    computed torque its exact trace. Both stable on the practical two-link case."""
    sc = load_scenario(CONFIGS / "two_link_practical.yaml")
    gains = {} if law == "computed_torque" else sc.spec.controller.gains
    report = check_scenario(sc.with_updates(controller={"name": law, "gains": gains}), points=2)
    names = ["stability_electrics"] + (["stability_perfect_current"] if law == "su1995" else [])
    for name in names:
        f = report.finding(name)
        assert f.level == "pass" and 0.5 < f.value < 1.0, f.message


def test_quick_check_gives_the_checks_answer():
    """``quick_check`` is the failing findings of the check's own ``divergence_findings`` at
    the same points but the simulated start-up (the run that follows is that simulation); a
    1 V supply that cannot hold the arm is a holding warning, not a predicted divergence (its
    runs sag and stay bounded)."""
    paper = load_scenario(CONFIGS / "two_link_paper.yaml")
    bad = paper.with_updates(plant={"electrical": {"J": 0.05}})  # unstable, no saturation
    failing = [f.name for f in divergence_findings(bad.build(), 2) if f.level == "fail"]
    before_run = [name for name in failing if name != "start_up"]
    assert before_run and [line.split(":")[0] for line in quick_check(bad.build(), 2)] == before_run
    report = check_scenario(bad, points=2)
    assert [f.name for f in report.findings if f.level == "fail"] == failing

    weak = load_scenario(CONFIGS / "two_link_practical.yaml").with_updates(
        plant={"electrical": {"voltage_limit": 1.0}}
    )
    setup = weak.build()
    assert quick_check(setup, 2) == []
    assert holding_warning(setup) is not None


@pytest.mark.slow
def test_check_agrees_with_the_run_on_every_law(tmp_path):
    """Issue 31's corpus on four arms (benchmarks/bench_check_agreement.py --laws runs all
    seven): init's motors, gains: auto and its variants (Γ×3, Γ×10, κ×10, Ts×10 with and
    without saturation, a thin boundary layer, a 1 V supply), su1995, computed torque and a
    user's PD, 2 s compiled runs: no run predicted to diverge that does not, every law a
    stability verdict, the quick check the check's answer, and ≥ 95 % of the diverging runs
    predicted (the issue's goal). Before the start-up criterion (``start_up``: the start-up
    simulated exactly without a saturation that holds the current) 9/12 = 0.75: double
    pendulum Γ×3 and κ×10, z1 Γ×3, all without saturation, are start-up runaways of the relay
    and its adaptation that no linearisation at a static point separates from runs that
    survive."""
    from rledctl.bench.check_agreement import law_corpus, run_agreement

    cases = law_corpus(tmp_path, ("two_link", "double_pendulum", "ur5", "z1"))
    out = run_agreement(cases)
    c = out["confusion"]
    assert c["diverged"] >= 5 and c["diverged_predicted"] >= 0.95 * c["diverged"], c
    assert c["false_diverges"] == [], c
    assert c["quick_check_disagrees"] == [], c
    for law in ("hybrid", "su1995", "computed_torque", "pd_current"):
        verdicts = c["verdicts_per_law"][law]
        assert set(verdicts) <= {"stable", "marginal", "diverges", "not analysed"}, verdicts
