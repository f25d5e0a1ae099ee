"""check ROBOT ACTUATORS (with the gains auto would change) and simulate's quick check."""

from __future__ import annotations

from pathlib import Path

from rledctl.cli.main import main

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def test_check_robot_actuators_explains_the_gains(capsys):
    act = str(CONFIGS / "double_pendulum_actuators.yaml")
    assert main(["check", "double_pendulum", act, "--points", "2"]) == 0
    out = capsys.readouterr().out
    assert "gain_design" in out and "holding" in out


def test_check_lists_what_auto_would_change(capsys):
    assert main(["check", str(CONFIGS / "two_link_paper.yaml"), "--points", "2"]) in (0, 1)
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "gain_design" in ln)
    assert "would change" in line and "Gamma: given (15, 15)" in line


def test_simulate_says_when_check_predicts_divergence(tmp_path, capsys):
    paper = tmp_path / "paper_gains.yaml"
    paper.write_text("name: hybrid\ngains: {}\n")  # the paper's two-link gains on a UR5
    argv = ["simulate", "ur5", str(CONFIGS / "ur5_actuators.yaml"), "--controller", str(paper)]
    code = main([*argv, "--refuse-unstable", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 1
    lines = [ln for ln in err.splitlines() if "check predicts divergence" in ln]
    assert len(lines) == 1 and "max|z|" in lines[0]
    assert "not simulated" in err
