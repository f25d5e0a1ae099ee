"""`rledctl simulate` and `rledctl compare`: outputs exist, --json parses, bad input is one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rledctl.cli.main import main

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def test_simulate_without_arguments_runs_the_paper_case_and_writes_its_outputs(tmp_path, capsys):
    code = main(["simulate", "--duration", "0.1", "--out", str(tmp_path / "o"), "--json"])
    out = capsys.readouterr().out
    assert code == 0
    metrics = json.loads(out)
    assert metrics["scenario"] == "two_link_paper" and metrics["status"] == "ok"
    assert len(metrics["rms_q_tilde"]) == 2
    for name in (
        "results.npz",
        "metrics.json",
        "signals.csv",
        "fig1_tracking_error_joint1.png",
        "fig2_tracking_error_joint2.png",
        "currents.png",
        "voltages.png",
    ):
        assert (tmp_path / "o" / name).is_file(), name


def test_simulate_robot_and_actuators_prints_a_metrics_table(tmp_path, capsys):
    code = main(
        [
            "simulate",
            "two_link",
            str(CONFIGS / "two_link_actuators.yaml"),
            "--duration",
            "0.05",
            "--out",
            str(tmp_path),
            "--no-figures",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "RMS q̃ last ¼" in out and "joint2" in out


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["simulate", "not_a_robot", "x.yaml"], "actuator file not found"),
        (
            ["simulate", "not_a_robot", str(CONFIGS / "two_link_actuators.yaml")],
            "unknown robot 'not_a_robot'",
        ),
        (["simulate", "missing_scenario.yaml"], "scenario file not found"),
        (["simulate", "two_link"], "give the actuator YAML too"),
        (["simulate", "--controller", "nope.yaml"], "nope.yaml: file not found"),
        (["compare", "missing.yaml"], "scenario file not found"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(argv, expected, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize("value", ["-1", "abc", "0", "nan"])
def test_bad_option_values_are_usage_errors(value, capsys):
    assert main(["simulate", "--duration", value]) == 2
    assert "--duration" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["simulate", "compare", "excite"])
def test_an_unknown_backend_is_a_usage_error_naming_the_backends(command, capsys):
    assert main([command, "--backend", "gpu", "--duration", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'gpu' (choose from 'compiled', 'python')" in err, err


def test_compare_json_has_one_row_per_controller_and_sensing(capsys):
    code = main(
        [
            "compare",
            str(CONFIGS / "two_link_paper.yaml"),
            "--duration",
            "0.05",
            "--sensing",
            "clean",
            "--json",
        ]
    )
    assert code == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["controller"] for r in rows] == [
        "hybrid",
        "su1995",
        "computed_torque",
        "hybrid_fixed",
    ]
    assert all(r["sensing"] == "clean" and r["status"] == "ok" for r in rows)


def test_check_reports_the_paper_gains_warning_and_exits_0(capsys):
    assert main(["check", str(CONFIGS / "two_link_paper.yaml"), "--points", "3"]) == 0
    out = capsys.readouterr().out
    assert "WARN  theorem_gamma" in out and "γ = 5.477 < max{1, κ} = 8" in out
    assert main(["check", str(CONFIGS / "two_link_paper.yaml"), "--points", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is True


@pytest.mark.parametrize("name", ["sinusoid", "point_to_point"])
def test_named_trajectories(name, tmp_path, capsys):
    code = main(
        [
            "simulate",
            "two_link",
            str(CONFIGS / "two_link_actuators.yaml"),
            "--trajectory",
            name,
            "--duration",
            "0.02",
            "--out",
            str(tmp_path),
            "--no-figures",
            "--json",
        ]
    )
    assert code == 0 and json.loads(capsys.readouterr().out)["status"] == "ok"


def test_unknown_trajectory_name_is_one_line(capsys):
    assert main(["simulate", "--trajectory", "zigzag", "--duration", "0.01"]) == 2
    assert "zigzag" in capsys.readouterr().err


def test_simulate_builds_its_scenario_and_designs_auto_gains_once(tmp_path, capsys, monkeypatch):
    """`rledctl simulate` (quick check, accuracy probe, run, saved scenario.yaml with the
    resolved gains) builds the scenario once, designs gains: auto once and chooses the plant
    step's joint groups once (issue 22: it was three builds and four designs); it derives the
    plant step's coefficients (its matrix exponentials) once and the true plant's α_ak once
    (issue 32: four and two), and writes the result directory once (it was twice: the data,
    then signals.csv in a second rename)."""
    import pinocchio as pin

    import rledctl.control.gain_design as gain_design
    import rledctl.sim.results as results
    import rledctl.sim.system as system
    from rledctl.sim.integrator import ExponentialRK4
    from rledctl.sim.scenario import Scenario
    from rledctl.symbolic.regressor import AugmentedRegressor

    # a cache of its own: the quick check is computed here, not read from an earlier run's
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))
    counts = {"build": 0, "design": 0, "integrator": 0, "exponentials": 0, "true_alpha": 0}
    counts["writes"] = 0

    def counting(name, fn, when=lambda *a: True):
        def wrapped(*args, **kwargs):
            counts[name] += bool(when(*args))
            return fn(*args, **kwargs)

        return wrapped

    def of_a_plant(_regressor, robot, *_):  # the plant's pin.Model: the true α_ak
        return isinstance(robot, pin.Model)

    monkeypatch.setattr(Scenario, "build", counting("build", Scenario.build))
    monkeypatch.setattr(gain_design, "design_gains", counting("design", gain_design.design_gains))
    monkeypatch.setattr(system, "integrator_for", counting("integrator", system.integrator_for))
    exponentials = counting("exponentials", ExponentialRK4.parameters)
    monkeypatch.setattr(ExponentialRK4, "parameters", exponentials)
    alpha = counting("true_alpha", AugmentedRegressor.alpha_ak, of_a_plant)
    monkeypatch.setattr(AugmentedRegressor, "alpha_ak", alpha)
    monkeypatch.setattr(results, "replace_dir", counting("writes", results.replace_dir))
    out = tmp_path / "o"
    code = main(
        ["simulate", str(CONFIGS / "ur5.yaml"), "--duration", "0.05", "--out", str(out)]
        + ["--no-figures", "--backend", "python"]
    )
    capsys.readouterr()
    assert code == 0
    assert counts == {
        "build": 1,
        "design": 1,
        "integrator": 1,
        "exponentials": 1,
        "true_alpha": 1,
        "writes": 1,
    }
    assert "gains: auto resolved to" in (out / "scenario.yaml").read_text()
    assert (out / "signals.csv").is_file()


def test_a_warm_rerun_reads_its_quick_check_from_the_disk_cache(tmp_path, monkeypatch):
    """issue 32: the quick check before a run (the linearised loop at 12 static points and the
    plant step's accuracy probe) and the plant step's joint groups and coefficients are stored
    on disk under the scenario's content: a second build of the same scenario reads the same
    answers and numbers (bit for bit), linearises nothing and takes no matrix exponential; an
    edited input file or a Setup changed after its build computes them again."""
    from dataclasses import replace

    import numpy as np

    import rledctl.sim.system as system
    import rledctl.studies.accuracy as accuracy
    import rledctl.studies.stability as stability
    from rledctl import cache
    from rledctl.sim.integrator import ExponentialRK4
    from rledctl.sim.scenario import load_scenario
    from rledctl.studies.check import accuracy_warning, quick_check

    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))
    counts = {"linearize": 0, "probe": 0, "groups": 0, "exponentials": 0}

    def counting(name, fn):
        def wrapped(*args, **kwargs):
            counts[name] += 1
            return fn(*args, **kwargs)

        return wrapped

    monkeypatch.setattr(stability, "linearize", counting("linearize", stability.linearize))
    monkeypatch.setattr(accuracy, "accuracy_probe", counting("probe", accuracy.accuracy_probe))
    monkeypatch.setattr(system, "integrator_for", counting("groups", system.integrator_for))
    exponentials = counting("exponentials", ExponentialRK4.coefficients)
    monkeypatch.setattr(ExponentialRK4, "coefficients", exponentials)
    actuators = tmp_path / "two_link_actuators.yaml"
    actuators.write_text((CONFIGS / "two_link_actuators.yaml").read_text())
    text = (CONFIGS / "two_link_paper.yaml").read_text()
    path = tmp_path / "paper.yaml"
    path.write_text(text)
    scenario = load_scenario(path)

    first = scenario.build()
    built = cache.usage()["analysis"]["entries"]  # the build's own (regressor columns, ...)
    answers = (quick_check(first), accuracy_warning(first))
    assert counts["linearize"] >= 2 and counts["probe"] == 1  # models (a) and (b)
    assert cache.usage()["analysis"]["entries"] >= built + 2  # the two answers
    numbers = first.parameter_values()
    assert counts["groups"] == 1 and counts["exponentials"] >= 1

    cache.clear(cache.MEMORY)  # a new process: nothing traced or derived in memory
    counts.update(linearize=0, probe=0, groups=0, exponentials=0)
    second = scenario.build()
    assert second.content_key == first.content_key is not None
    assert (quick_check(second), accuracy_warning(second)) == answers
    assert second.integrator.groups == first.integrator.groups
    for section, values in second.parameter_values().items():
        for name, value in values.items():
            np.testing.assert_array_equal(value, numbers[section][name], f"{section}.{name}")
    assert counts == {"linearize": 0, "probe": 0, "groups": 0, "exponentials": 0}

    changed = second.with_changes(settings=replace(second.settings, Ts=second.settings.Ts / 2))
    assert changed.content_key is None  # not the content it was built from: computed
    quick_check(changed)
    assert counts["linearize"] >= 2

    actuators.write_text(actuators.read_text() + "# edited\n")  # other bytes: another key
    counts.update(linearize=0)
    edited = load_scenario(path).build()
    assert edited.content_key != first.content_key
    assert quick_check(edited) == answers[0] and counts["linearize"] >= 2


def test_the_sensing_flags_set_the_runs_measurement_and_change_its_metrics(tmp_path, capsys):
    """issue 31: ``--current-noise 5 --encoder-counts 1024`` gave metrics bit-identical to the
    clean run (they only declared an uncertainty: set). Now they are the run's sensing: the
    run equals the API's run of the scenario with that measurement: section, bit for bit;
    the declaring flags are spelt --declare-...; the saved scenario says which is which."""
    import yaml

    from rledctl.sim.results import SimResult
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario

    base = ["simulate", "--duration", "0.05", "--no-check", "--no-figures", "--json"]
    sensing = ["--current-noise", "5", "--encoder-counts", "1024", "--noise-seed", "3"]
    runs = {}
    for name, extra in (
        ("clean", []),
        ("sensed", sensing),
        ("declared", ["--declare-current-noise", "5", "--declare-encoder-counts", "1024"]),
    ):
        assert main([*base, *extra, "--out", str(tmp_path / name)]) == 0
        capsys.readouterr()
        runs[name] = SimResult.load(tmp_path / name)
    expected = simulate(
        load_scenario(canonical_scenario_path())
        .with_updates(simulation={"duration": 0.05})
        .with_updates(measurement={"current_noise_std": 5.0, "encoder_counts": 1024, "seed": 3}),
        progress=False,
    )
    assert (runs["sensed"].u == expected.u).all() and (runs["sensed"].q == expected.q).all()
    assert abs(runs["sensed"].u - runs["clean"].u).max() > 1.0  # 5 A of noise: volts apart
    # declared only (the paper gains are not auto): the run's sensing is the clean one
    assert (runs["declared"].u == runs["clean"].u).all()
    saved = yaml.safe_load((tmp_path / "sensed" / "scenario.yaml").read_text())
    assert saved["measurement"]["current_noise_std"] == 5.0
    assert saved["measurement"]["encoder_counts"] == 1024 and saved["measurement"]["seed"] == 3
    declared = yaml.safe_load((tmp_path / "declared" / "scenario.yaml").read_text())
    assert declared["uncertainty"]["measurement"]["current_noise_std"] == 5.0


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        (["simulate", "--seed", "3"], "--noise-seed N (the run's measurement noise) or --sample"),
        (["check", "--seed", "3"], "--noise-seed N"),
        (["regressor", "two_link", "--check", "--seed", "1"], "--check-seed N"),
        (["excite", "two_link", "x.yaml", "--duration", "1", "--seed", "1"], "--excitation-seed"),
    ],
)
def test_the_old_seed_option_is_refused_with_the_names_that_replace_it(argv, hint, capsys):
    """issue 31: ``--seed`` meant three things (the sampled plants' seed in simulate, check and
    tune; the regressor check's states; excite's random starts): each has its own name now."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "error: --seed was renamed: " in err and hint in err, err
