"""The law contract enforced, and a user's errors at their place (control/law.py
checked_update, user_error; control/registry.py).

Each case is a small plugin written to tmp_path and run through ``rledctl simulate`` on both
backends: a law that writes to itself is refused with the attribute named (it used to run
and give backend-dependent results: the trace froze one sample); extra signals a law returns
are logged, equal on both backends; a plugin failing at import, a factory given a gain it does
not take, ``parameters()`` or ``update`` raising, and Python control flow on a traced symbol
are one line naming the user's file and line (they used to be a bare ``ZeroDivisionError``
or an ``internal error``).
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from law_files import gravity_p_law

from rledctl.cli.main import main
from rledctl.sim.results import SimResult

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
BACKENDS = ("python", "compiled")


def _plugin(tmp_path: Path, name: str, update="", init="", params="", signals="", gains=None):
    """laws.py (a gravity P law with two attributes, ``acc`` and ``count``, and these edits)
    and a 0.02 s two-link scenario naming it; the scenario path."""
    folder = tmp_path / name
    folder.mkdir()
    init = "self.acc = np.zeros(self.n)\nself.count = 0.0\n" + textwrap.dedent(init)
    text = gravity_p_law(name, update=update, init=init, params=params, signals=signals)
    (folder / "laws.py").write_text(text)
    data = yaml.safe_load((CONFIGS / "two_link_practical.yaml").read_text())
    data["actuators"] = str(CONFIGS / data["actuators"])
    data["controller"] = {"plugin": "laws.py", "name": name, "gains": gains or {}}
    data["simulation"].update(duration=0.02, log_every=1)
    data["name"] = name
    path = folder / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _line_of(path: Path, text: str) -> int:
    """The 1-based line of ``text`` in ``path``."""
    return next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if text in ln)


def _simulate(scenario: Path, backend: str, capsys, out: Path | None = None):
    argv = ["simulate", str(scenario), "--backend", backend, "--no-check", "--no-figures"]
    argv += ["--out", str(out or scenario.parent / f"out_{backend}")]
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.err


def _one_error(code: int, err: str) -> str:
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.startswith("rledctl: error:")]
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


# --------------------------------------------------------------------------- self-writes


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "write, attribute, init",
    [
        ('self.acc += y["q"]', "self.acc", ""),  # an array: in place with NumPy, rebound traced
        ("self.count = self.count + 1.0", "self.count", ""),  # a float rebound
        ("self.last_q = q", "self.last_q", ""),  # an attribute added
        # an array inside a dict attribute changed in place (no attribute is set: the copy
        # of the law's arrays around the call sees it; the law's update line is named)
        (
            'self.table["k"][0] = 1.0 if ops.symbolic else float(q[0])',
            "self.table['k']",
            '        self.table = {"k": np.zeros(1)}\n',
        ),
    ],
)
def test_a_law_that_writes_to_itself_is_refused_with_the_attribute(
    tmp_path, capsys, backend, write, attribute, init
):
    scenario = _plugin(tmp_path, "acc_law", update=write, init=init)
    line = _one_error(*_simulate(scenario, backend, capsys))
    assert "law 'acc_law' writes to itself in update" in line or (
        "law 'acc_law' (" in line and "writes to itself in update" in line
    ), line
    assert f"{attribute} (" in line and "initial_state()" in line, line
    laws = scenario.parent / "laws.py"
    n = _line_of(laws, write if "table" not in write else "def update(")
    assert f"laws.py:{n}" in line, line  # the line that wrote, or the law's update
    assert not (scenario.parent / f"out_{backend}").exists()


def test_a_law_stepped_by_hand_is_held_to_the_contract_too(tmp_path):
    from rledctl.control import LawStepper
    from rledctl.errors import ConfigError
    from rledctl.sim.scenario import load_scenario

    setup = load_scenario(_plugin(tmp_path, "acc_step", update='self.acc += y["q"]')).build()
    stepper = LawStepper(setup.controller)
    with pytest.raises(ConfigError, match=r"writes to itself in update: self\.acc"):
        stepper.reset(0.0, setup.q0, np.zeros(2))


# --------------------------------------------------------------------------- extra signals


def test_a_laws_extra_signals_are_logged_on_both_backends_alike(tmp_path, capsys):
    """tau (n,) and err2 = |q_d − q|² (a scalar): in the result, its file and signals.csv."""
    scenario = _plugin(
        tmp_path,
        "extra_signals",
        signals=', "tau": tau, "err2": ops.dot(r["q_d"] - q, r["q_d"] - q)',
    )
    results = {}
    for backend in BACKENDS:
        code, err = _simulate(scenario, backend, capsys)
        assert code == 0, err
        out = scenario.parent / f"out_{backend}"
        results[backend] = SimResult.load(out)
        header = (out / "signals.csv").read_text().splitlines()[0].split(",")
        assert header[-3:] == ["law_tau_joint1", "law_tau_joint2", "law_err2_0"], header
    p, c = results["python"], results["compiled"]
    assert list(p.law_signals) == list(c.law_signals) == ["tau", "err2"]
    assert p.law_signals["tau"].shape == (201, 2) and p.law_signals["err2"].shape == (201, 1)
    for key in ("tau", "err2"):
        np.testing.assert_allclose(c.law_signals[key], p.law_signals[key], rtol=1e-9, atol=1e-12)
    e = p.q_des - p.q  # the oracle: err2 from the logged q and q_d
    np.testing.assert_allclose(p.law_signals["err2"][:, 0], np.sum(e * e, axis=1), rtol=1e-12)


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_plugin_failing_at_import_names_its_file_and_line(tmp_path, capsys, backend):
    scenario = _plugin(tmp_path, "broken_import", init="")
    laws = scenario.parent / "laws.py"
    laws.write_text(laws.read_text() + "\nSCALE = 1.0 / 0.0\n")
    line = _one_error(*_simulate(scenario, backend, capsys))
    n = _line_of(laws, "SCALE = 1.0 / 0.0")
    assert line.startswith("rledctl: error: controller plugin ")
    assert line.endswith(f"/laws.py:{n}: ZeroDivisionError: float division by zero"), line


def test_a_gain_the_factory_does_not_take_names_the_factory_line(tmp_path, capsys):
    scenario = _plugin(tmp_path, "typo_gain", gains={"Kq": 1.0})
    line = _one_error(*_simulate(scenario, "compiled", capsys))
    n = _line_of(scenario.parent / "laws.py", "register_law(")
    assert "controller 'typo_gain' factory " in line and f"/laws.py:{n}: TypeError" in line
    assert "unexpected keyword argument 'Kq'" in line, line


#: A law's error at each stage it can fail in: (law name, _plugin's edits, backend, the line
#: it is on, the part of the message that names the stage, the message's end or middle).
STAGE_ERRORS = [
    (
        "bad_parameters",
        {"params": ', "bad": 1.0 / (self.Kp - self.Kp)'},
        "python",
        '"bad": 1.0',
        "law 'bad_parameters' parameters() ",
        "ZeroDivisionError: float division by zero",
    ),
    *(
        (
            "bad_update",
            {"update": "scale = 1.0 / 0.0"},
            backend,
            "scale = 1.0 / 0.0",
            "law 'bad_update' update ",
            "ZeroDivisionError: float division by zero",
        )
        for backend in BACKENDS
    ),
    (  # past the samples the contract checks (0 and 1): a NumPy-only branch, so that only
        # the python backend gets there, and its loop still names the line
        "late_error",
        {"update": 'if not ops.symbolic and r["t"] > 0.0015:\n    {}["missing"]'},
        "python",
        '{}["missing"]',
        "law 'late_error' update ",
        "KeyError: 'missing'",
    ),
    (
        "if_first",
        {"update": "if first:\n    tau = 0.0 * tau"},
        "compiled",
        "if first:",
        "law 'if_first' update ",
        "Python control flow on a traced symbol",
    ),
]


@pytest.mark.parametrize(("name", "edits", "backend", "marker", "stage", "message"), STAGE_ERRORS)
def test_a_law_failing_names_its_stage_and_line(
    tmp_path, capsys, name, edits, backend, marker, stage, message
):
    scenario = _plugin(tmp_path, name, **edits)
    line = _one_error(*_simulate(scenario, backend, capsys))
    n = _line_of(scenario.parent / "laws.py", marker)
    assert stage in line and f"/laws.py:{n}: {message}" in line, line
    if name == "if_first":
        assert "ops.where(condition, a, b)" in line, line


def test_debug_shows_the_users_traceback(tmp_path, capsys):
    scenario = _plugin(tmp_path, "debug_me", update="scale = 1.0 / 0.0")
    argv = ["--debug", "simulate", str(scenario), "--backend", "python", "--no-check"]
    with pytest.raises(Exception) as info:
        main([*argv, "--no-figures", "--out", str(tmp_path / "o")])
    cause = info.value.__cause__
    assert isinstance(cause, ZeroDivisionError)
    assert cause.__traceback__ is not None


def test_json_output_is_untouched_by_a_refused_law(tmp_path, capsys):
    scenario = _plugin(tmp_path, "json_acc", update='self.acc += y["q"]')
    argv = ["simulate", str(scenario), "--json", "--no-check", "--no-figures"]
    code = main([*argv, "--out", str(tmp_path / "o")])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == "" and "self.acc" in captured.err
