"""A law author's path (issue 25): plugins import the modules beside them, on a sweep's
workers too; ``--controller FILE`` resolves its plugin against that file; the export names and
documents the law it exports (its name, its own parameter texts, nothing of the redesign);
``rledctl simulate`` prints only what the law has; ``rledctl bench --law`` times a user's law.

(The model functions are tests/test_model_functions.py; the docs page end to end is
tests/test_custom_laws_page.py; the sweep's timing columns are in tests/test_ensemble.py.)
"""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest
from law_files import gravity_p_law
from sweep_cli import kp_sweep

from rledctl.cli.main import main
from rledctl.control import Law, load_plugin
from rledctl.control.law import docstring_fields
from rledctl.errors import ConfigError

HERE = Path(__file__).resolve().parent
CONFIGS = HERE.parent / "configs"

#: A law in a folder of its own, importing a helper beside it (relatively).
HELPER = '''
def torque(ops, q, q_d, Kp):
    """Kp (q_d - q) [N·m]."""
    return Kp * (q_d - q)
'''
LAW = {
    "imports": "from .helper import torque",
    "doc": "P on q with the nominal gravity, for the tests.",
    "parameters_doc": """The gains.

        Kp: proportional gain [N·m/rad]
        R0: my resistance of the
            motor windings [Ohm]
        """,
    "cls": "GravityP",
    "torque": 'torque(ops, q, r["q_d"], p["Kp"])',
}


def _law_folder(root: Path, name: str, helper: str = HELPER) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    (root / "helper.py").write_text(helper)
    (root / "laws.py").write_text(gravity_p_law(name, **LAW))
    return root / "laws.py"


# --------------------------------------------------------------------------- plugins


def test_a_plugin_imports_its_sibling_and_two_folders_do_not_share_one(tmp_path):
    a = load_plugin(str(_law_folder(tmp_path / "a", "sibling_a")))
    b_helper = HELPER.replace("Kp * (q_d - q)", "2.0 * Kp * (q_d - q)")
    b = load_plugin("laws.py", _law_folder(tmp_path / "b", "sibling_b", b_helper).parent)
    one = np.ones(2)
    assert a.torque(None, 0 * one, one, 3.0).tolist() == [3.0, 3.0]
    assert b.torque(None, 0 * one, one, 3.0).tolist() == [6.0, 6.0]  # its own helper
    assert load_plugin(str(tmp_path / "a" / "laws.py")) is a  # once
    bad = tmp_path / "c"
    bad.mkdir()
    (bad / "helper.py").write_text(HELPER)
    (bad / "laws.py").write_text("import helper\n")
    with pytest.raises(
        ConfigError, match=r"No module named 'helper' \(.*from \.helper import"
    ) as e:
        load_plugin(str(bad / "laws.py"))
    assert "\n" not in str(e.value)


def _scenario(folder: Path, law: str, duration: float = 0.05) -> Path:
    path = folder / "scenario.yaml"
    path.write_text(
        textwrap.dedent(
            f"""\
            name: author
            robot: two_link
            actuators: {CONFIGS / "two_link_actuators.yaml"}
            trajectory: {{type: sinusoid, offset: [0.5, 0.25], amplitude: [0.3, 0.2],
                          frequency: [0.25, 0.4]}}
            initial: {{q_offset: [0.02, -0.02], q_dot: desired}}
            controller: {{plugin: laws.py, name: {law}, gains: {{Kp: 300.0}}}}
            simulation: {{Ts: 1.0e-4, duration: {duration}, log_every: 10}}
            """
        )
    )
    return path


def test_a_sweeps_worker_imports_a_plugin_with_a_sibling(tmp_path, capsys):
    folder = tmp_path / "law"
    _law_folder(folder, "sibling_sweep")
    _scenario(folder, "sibling_sweep", 0.02)
    sweep, out = folder / "sweep.yaml", tmp_path / "out"
    rows = kp_sweep(sweep, "scenario.yaml", 0.02, "python", [100.0, 300.0], out, capsys)
    assert {r["controller"] for r in rows} == {"sibling_sweep"}
    assert all(r["wall_time_s"] > 0 for r in rows)  # one task per point: its own time


# --------------------------------------------------------------------------- export


def test_export_controller_file_resolves_its_plugin_and_names_and_documents_the_law(
    tmp_path, monkeypatch, capsys
):
    folder = tmp_path / "mine"
    _law_folder(folder, "gravity_p")
    (folder / "controller.yaml").write_text("plugin: laws.py\nname: gravity_p\ngains: {Kp: 250}\n")
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the plugin is relative to the controller file, not here
    args = ["export", "two_link", str(CONFIGS / "two_link_actuators.yaml")]
    args += ["--controller", str(folder / "controller.yaml"), "--no-build", "--json"]
    assert main([*args, "--out", str(tmp_path / "c")]) == 0, capsys.readouterr().err
    summary = json.loads(capsys.readouterr().out)
    assert summary["name"] == "two_link_gravity_p" and summary["law"] == "gravity_p"
    readme = (tmp_path / "c" / "README.md").read_text()
    header = (tmp_path / "c" / "two_link_gravity_p_controller.h").read_text()
    assert readme.startswith("# `two_link_gravity_p`: the exported 'gravity_p' controller")
    assert "GravityP: P on q with the nominal gravity, for the tests." in readme
    assert "| `Kp` | 0 | 1 | 250 | proportional gain [N·m/rad] |" in readme
    assert "my resistance of the motor windings [Ohm] |" in readme  # not eq. (17)'s R0
    assert "undocumented (document it in GravityP.parameters)" in readme  # KN0
    assert "double R0[2];" in header and "/* my resistance of the motor windings [Ohm] */" in header
    for text in (readme, header):
        for redesign in ("eq. (17)", "w̄", "w_bar", "gamma", "α̂(0)", ", )"):
            assert redesign not in text, redesign
    assert "not returned by this controller (it has no gains map)" in header
    manifest = json.loads((tmp_path / "c" / "two_link_gravity_p_controller.json").read_text())
    docs = {p["name"]: p["doc"] for p in manifest["params"]}
    assert docs["Kp"] == "proportional gain [N·m/rad]" and manifest["law_class"] == "GravityP"


def test_built_in_laws_keep_their_own_parameter_texts(tmp_path):
    from rledctl.export import export_controller
    from rledctl.sim.scenario import load_scenario

    gains = load_scenario(CONFIGS / "two_link_paper.yaml").spec.controller.gains
    sc = load_scenario(CONFIGS / "two_link_paper.yaml").with_updates(
        controller={"name": "su1995", "gains": {**gains, "velocity": "difference"}}
    )
    art = export_controller(sc, tmp_path / "c", build=False)
    header = (art.out_dir / "two_link_paper_controller.h").read_text()
    assert "nominal armature resistance per joint [Ohm], eq. (17)" in header  # inherited
    assert "2 gamma (w_dot = -2 gamma w + gamma^2 q_tilde_dot)" in header  # su1995's own
    assert "undocumented" not in header
    assert "gamma, boundary_layer must be > 0" in header  # it has a gains map


def test_docstring_fields_reads_name_meaning_lines():
    doc = """The numbers.

        Kp: position gain [1/s²]
        - ``Kd``: velocity gain
          [1/s], continued
        Not a field, prose.
        gamma: other
    """
    assert docstring_fields(doc) == {
        "Kp": "position gain [1/s²]",
        "Kd": "velocity gain [1/s], continued",
        "gamma": "other",
    }

    class Documented(Law):
        name = "documented"

        def initial_state(self):
            return {}

        def parameters(self):
            """Kp: position gain [1/s²]
            other: not a parameter of this law"""
            return {"Kp": np.ones(1), "Kd": np.ones(1)}

        def update(self, ops, x, y, r, p, first):
            raise NotImplementedError

    assert Documented(2, 1e-4).parameter_docs() == {"Kp": "position gain [1/s²]"}


# --------------------------------------------------------------------------- simulate, bench


def test_simulate_prints_only_what_the_law_has_and_a_true_wall_time(tmp_path, capsys):
    folder = tmp_path / "law"
    _law_folder(folder, "gravity_print")
    scenario = _scenario(folder, "gravity_print")
    args = ["simulate", str(scenario), "--no-figures", "--no-check"]
    assert main([*args, "--out", str(tmp_path / "o")]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "α̂" not in out and "δ̂" not in out and "None" not in out, out
    assert "wall 0.0 s" not in out and "to build or load the compiled loop" in out, out
    hybrid = ["simulate", str(CONFIGS / "two_link_paper.yaml"), "--duration", "0.05"]
    assert main([*hybrid, "--no-figures", "--no-check", "--out", str(tmp_path / "h")]) == 0
    assert "α̂ in Π: True; δ̂ non-decreasing: True" in capsys.readouterr().out


def test_bench_law_times_a_plugin_law_against_the_redesign(tmp_path, capsys):
    from rledctl.bench.laws import law_controller

    two = tmp_path / "two.py"
    two.write_text(
        "from rledctl.control.examples import register_pd_current\n"
        "register_pd_current('bench_two_a'); register_pd_current('bench_two_b')\n"
    )
    with pytest.raises(ConfigError, match=r"registers bench_two_a, bench_two_b: name the law"):
        law_controller(str(two))
    assert law_controller(f"{two}:bench_two_b")["name"] == "bench_two_b"
    with pytest.raises(ConfigError, match="no law 'nope'"):
        law_controller(f"{two}:nope")
    folder = tmp_path / "law"
    _law_folder(folder, "gravity_bench")
    scenario = _scenario(folder, "gravity_bench")
    args = ["bench", str(scenario), "--law", f"{folder / 'laws.py'}:gravity_bench"]
    assert main([*args, "--json"]) == 0, capsys.readouterr().err
    result = json.loads(capsys.readouterr().out)
    (row,) = result["results"]
    assert row["benchmark"] == "law_vs_redesign" and row["unit"] == "ratio" and row["value"] > 0
    d = row["details"]
    assert d["user_law"] == "gravity_bench" and d["redesign"] == "hybrid" and d["compiled"]
    assert d["user_us"] > 0 and d["redesign_us"] > 0
    assert d["step_instructions"]["user"] != d["step_instructions"]["redesign"]
    assert main(["bench", str(scenario)]) == 2
    assert "only with --law" in capsys.readouterr().err
