"""Laws written once: a user's law compiles, sweeps and agrees; velocity-freeness is enforced
on both backends; malformed laws fail with one line.

The user's law lives in tests/custom_laws.py (not in rledctl) and is loaded as a plugin.
"""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from sweep_cli import kp_sweep

from rledctl.cli.main import main
from rledctl.control import Law, LawContext, build_law, load_plugin, register_law
from rledctl.errors import ConfigError
from rledctl.sim.compiled import build_closed_loop, run_compiled
from rledctl.sim.python_backend import run_python
from rledctl.sim.results import SimResult
from rledctl.sim.scenario import load_scenario

HERE = Path(__file__).resolve().parent
CONFIGS = HERE.parent / "configs"
PLUGIN = HERE / "custom_laws.py"


def _scenario_file(tmp_path: Path, controller: dict, duration: float = 1.0) -> Path:
    """configs/two_link_practical.yaml with another controller, written beside a copy."""
    import yaml

    data = yaml.safe_load((CONFIGS / "two_link_practical.yaml").read_text())
    data["actuators"] = str(CONFIGS / data["actuators"])
    data["controller"] = controller
    data["simulation"]["duration"] = duration
    data["name"] = "custom_law"
    path = tmp_path / "custom.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _pd(tmp_path, duration=1.0, **gains):
    ctrl = {"plugin": str(PLUGIN), "name": "pd_current", "gains": gains}
    return load_scenario(_scenario_file(tmp_path, ctrl, duration))


# --------------------------------------------------------------------------- a user's law


def test_a_user_law_from_a_test_file_runs_compiled_and_agrees_with_python(tmp_path):
    scenario = _pd(tmp_path, 1.0, Kp=400.0, Kd=40.0)
    compiled, python = run_compiled(scenario.build()), run_python(scenario.build())
    assert compiled.info["controller"] == "pd_current" and compiled.info["compiled_code"]
    assert compiled.info["status"] == python.info["status"] == "ok"
    dq = float(np.max(np.abs(compiled.q - python.q)))
    du = float(np.max(np.abs(compiled.u - python.u)))
    assert dq < 1e-12 and du < 1e-9, f"max|Δq| = {dq:.3e} rad, max|Δu| = {du:.3e} V"
    m = compiled.metrics
    first = np.sqrt(np.mean(compiled.q_tilde[compiled.t <= 0.25] ** 2, axis=0))
    last = np.asarray(m["rms_q_tilde_last_quarter"])
    assert np.all(last < first / 3), f"PD does not reduce the error: {first} → {last}"


def test_a_user_law_runs_in_rledctl_sweep_on_the_compiled_backend(tmp_path, capsys):
    base = _scenario_file(tmp_path, {"plugin": str(PLUGIN), "name": "pd_current"}, 0.2)
    sweep, out = tmp_path / "sweep.yaml", tmp_path / "out"
    rows = kp_sweep(sweep, base, 0.2, "compiled", [100.0, 400.0], out, capsys)
    assert len(rows) == 2 and {r["controller"] for r in rows} == {"pd_current"}, rows
    assert rows[0]["rms_last_quarter_max"] != rows[1]["rms_last_quarter_max"]


# --------------------------------------------------------------------------- velocity-freeness


class _Peeking(Law):
    """Declares (q, I) but reads q̇: must not build on either backend."""

    name = "peeking"
    inputs = ("q", "I")

    def __init__(self, ctx):
        super().__init__(ctx.robot.n, ctx.Ts)
        self.trajectory = ctx.trajectory

    def initial_state(self):
        return {}

    def parameters(self):
        return {}

    def update(self, ops, x, y, r, p, first):
        u = -1.0 * y["q_dot"]
        return u, {"I_d": 0.0 * u}, {}


def _setup_with(law_factory, tmp_path):
    setup = load_scenario(CONFIGS / "two_link_practical.yaml").with_updates(
        simulation={"duration": 0.01}
    )
    setup = setup.build()
    ctx = LawContext(setup.robot, setup.regressor, setup.actuators, setup.trajectory, 1e-4)
    setup.controller = law_factory(ctx)
    return setup


def test_a_law_reading_an_undeclared_velocity_fails_to_build_with_one_line(tmp_path):
    setup = _setup_with(_Peeking, tmp_path)
    match = r"law 'peeking' reads the measurement 'q_dot' but declares only inputs \('q', 'I'\)"
    with pytest.raises(ConfigError, match=match) as compiled:
        build_closed_loop(setup)
    with pytest.raises(ConfigError, match=match):
        run_python(setup)
    assert "\n" not in str(compiled.value)


def test_a_law_smuggling_a_symbol_in_is_refused_by_casadi(tmp_path):
    hidden = ca.SX.sym("q_dot_true", 2)

    class Smuggler(_Peeking):
        name = "smuggler"

        def update(self, ops, x, y, r, p, first):
            u = 0.0 * y["q"] + (hidden if ops.symbolic else np.zeros(2))
            return u, {"I_d": 0.0 * u}, {}

    with pytest.raises(ConfigError, match="smuggler.*free variables"):
        build_closed_loop(_setup_with(Smuggler, tmp_path))


@pytest.mark.parametrize(
    ("name", "gains", "reads_velocity"),
    [
        ("hybrid", {}, False),
        ("hybrid_fixed", {}, False),
        ("su1995", {"velocity": "difference"}, False),
        ("pd_current", {}, False),
        ("su1995", {"velocity": "measured"}, True),
        ("computed_torque", {}, True),
    ],
)
def test_u_depends_on_the_plant_velocity_only_for_laws_that_declare_it(name, gains, reads_velocity):
    """Structural sparsity of ∂u_k/∂q̇_k in the traced sample: zero for velocity-free laws."""
    load_plugin(str(PLUGIN))
    scenario = load_scenario(CONFIGS / "two_link_paper.yaml")
    base = {} if name in ("computed_torque", "pd_current") else scenario.spec.controller.gains
    setup = scenario.with_updates(
        controller={"name": name, "gains": {**base, **gains}}, simulation={"duration": 0.01}
    ).build()
    loop = build_closed_loop(setup)
    X, r, p = (ca.SX.sym(k, loop.step.size1_in(i)) for i, k in enumerate(("X", "r", "p")))
    y = loop.step(X, r, p)[1]
    n = loop.n
    u = y[loop.signals.slices["u"]]
    dudv = ca.jacobian(u, X[n : 2 * n])
    assert (dudv.nnz() > 0) is reads_velocity, f"{name}: ∂u/∂q̇ has {dudv.nnz()} non-zeros"
    assert ("q_dot" in setup.controller.inputs) is reads_velocity


# --------------------------------------------------------------------------- malformed laws


def test_a_law_returning_other_state_fields_is_one_line(tmp_path):
    class Forgetful(_Peeking):
        name = "forgetful"

        def initial_state(self):
            return {"memory": np.zeros(2)}

        def update(self, ops, x, y, r, p, first):
            u = 0.0 * y["q"]
            return u, {"I_d": u}, {}

    for run in (build_closed_loop, run_python):
        with pytest.raises(ConfigError, match="forgetful.*state fields \\[\\].*\\['memory'\\]"):
            run(_setup_with(Forgetful, tmp_path))


def test_registry_protects_built_in_names_and_checks_factories(tmp_path):
    with pytest.raises(ConfigError, match="'hybrid' is a built-in law"):
        register_law("hybrid", lambda gains, ctx: None)
    register_law("not_a_law", lambda gains, ctx: object())
    ctx = LawContext(None, None, None, None, 1e-4)
    with pytest.raises(ConfigError, match="not_a_law.*returned object, not a Law"):
        build_law("not_a_law", {}, ctx)
    known = r"unknown controller 'nope' \(available: hybrid, su1995, computed_torque, hybrid_fixed"
    with pytest.raises(ConfigError, match=known):
        build_law("nope", {}, ctx)
    with pytest.raises(ConfigError, match="plugin .*missing.py: file not found"):
        load_plugin("missing.py", tmp_path)
    bad = tmp_path / "bad_law.py"
    bad.write_text("raise ValueError('broken on purpose')\n")
    with pytest.raises(ConfigError, match="bad_law.py:1: ValueError: broken on purpose"):
        load_plugin(str(bad))


def test_cli_simulate_with_a_plugin_law_and_a_peeking_law(tmp_path, capsys):
    good = _scenario_file(tmp_path, {"plugin": str(PLUGIN), "name": "pd_current"}, 0.05)
    code = main(
        [
            "simulate",
            str(good),
            "--json",
            "--no-figures",
            "--no-check",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert json.loads(capsys.readouterr().out)["status"] == "ok"
    assert SimResult.load(tmp_path / "o").info["controller"] == "pd_current"
    plugin = tmp_path / "peek.py"
    plugin.write_text(
        "import numpy as np\n"
        "from rledctl.control import register_law\n"
        f"import sys; sys.path.insert(0, {str(HERE)!r})\n"
        "from test_laws import _Peeking\n"
        "register_law('peeking', lambda gains, ctx: _Peeking(ctx))\n"
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        good.read_text().replace(str(PLUGIN), str(plugin)).replace("pd_current", "peeking")
    )
    code = main(["simulate", str(bad), "--no-figures", "--no-check", "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "declares only inputs" in err, err
