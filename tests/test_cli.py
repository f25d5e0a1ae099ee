"""The ``rledctl`` command, run in-process through ``main([...])`` (and once as a script)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from rledctl.cli.main import main

TOL = 1e-10


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_robots_lists_two_link_and_panda_with_their_dof(capsys):
    code, out, err = _run(capsys, "robots", "--json")
    assert code == 0, err
    robots = {r["name"]: r for r in json.loads(out)["robots"]}
    assert robots["two_link"]["n"] == 2 and robots["two_link"]["source"] == "bundled"
    assert robots["panda"]["n"] == 7
    assert robots["panda"]["locked_joints"] == ["panda_finger_joint1", "panda_finger_joint2"]
    assert robots["kinova"]["joint_types"].count("continuous") == 3

    code, out, _ = _run(capsys, "robots")
    assert code == 0
    lines = {line.split()[0]: line.split() for line in out.splitlines() if line.strip()}
    assert lines["two_link"][2] == "2" and lines["panda"][2] == "7"


def test_robots_lists_a_robot_that_fails_to_load_with_its_error(capsys, monkeypatch):
    import rledctl.model.robot

    real = rledctl.model.robot.load_robot

    def failing(name, *a, **k):
        if name == "ur3":
            raise rledctl.model.robot.ModelError("ur3: broken on purpose\nsecond line")
        return real(name, *a, **k)

    monkeypatch.setattr(rledctl.model.robot, "load_robot", failing)
    code, out, _ = _run(capsys, "robots", "--json")
    assert code == 0
    robots = {r["name"]: r for r in json.loads(out)["robots"]}
    assert robots["ur3"]["error"] == "ModelError: ur3: broken on purpose; second line"
    assert robots["ur5"]["n"] == 6


def test_regressor_check_json_reports_all_identities_to_round_off(capsys):
    code, out, err = _run(capsys, "regressor", "two_link", "--check", "--json")
    assert code == 0, err
    result = json.loads(out)  # stdout is one JSON object and nothing else
    assert result["n"] == 2 and result["m_total"] == 10 and result["row_sizes"] == [6, 4]
    assert [len(r["parameters"]) for r in result["rows"]] == [6, 4]
    check = result["check"]
    assert check["samples"] == 200 and check["ok"] is True
    assert set(check["errors"]) == {
        "Y_vs_regressor",
        "Y_pi_vs_rnea",
        "phi_alpha_vs_rnea",
        "phi_outside_blocks",
    }
    for name, error in check["errors"].items():
        assert error < TOL, f"{name}: {error:.3e}"


def test_regressor_check_fails_with_exit_code_1_when_an_identity_breaks(capsys, monkeypatch):
    import rledctl.symbolic.validation

    def broken(reg, samples=200, seed=0):
        errors = dict.fromkeys(("Y_vs_regressor", "Y_pi_vs_rnea", "phi_alpha_vs_rnea"), 0.0)
        errors["phi_outside_blocks"] = 1e-3
        return {"samples": samples, "seed": seed, "tolerance": TOL, "errors": errors, "ok": False}

    monkeypatch.setattr(rledctl.symbolic.validation, "check_regressor", broken)
    code, out, err = _run(capsys, "regressor", "two_link", "--check")
    assert code == 1
    assert "CHECK FAILED" in out
    assert "phi_outside_blocks" in err and len(err.strip().splitlines()) == 1


def test_regressor_text_output_names_sum_m_row_sizes_and_parameters(capsys):
    code, out, err = _run(capsys, "regressor", "ur5")
    assert code == 0, err
    assert "Σm_i      140" in out
    assert "n = 6" in out
    assert "row 6 (wrist_3_joint, m_6 = 8)" in out
    assert "J[wrist_3_joint]" in out
    assert "derived   in" in out


def test_unknown_robot_is_one_line_on_stderr_with_exit_code_2(capsys):
    code, out, err = _run(capsys, "regressor", "no_such_robot")
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("rledctl: error: ") and "no_such_robot" in lines[0]
    assert "Traceback" not in err


def test_missing_urdf_path_is_one_line_on_stderr_with_exit_code_2(capsys, tmp_path):
    missing = tmp_path / "nowhere" / "arm.urdf"
    code, _, err = _run(capsys, "regressor", str(missing))
    assert code == 2
    assert err.strip().splitlines() == [f"rledctl: error: {missing}: URDF file not found"]


def test_os_errors_that_leak_are_user_errors(capsys, monkeypatch):
    import rledctl.model.robot

    def unreadable(*a, **k):
        raise PermissionError(13, "Permission denied", "/some/arm.urdf")

    monkeypatch.setattr(rledctl.model.robot, "load_robot", unreadable)
    code, _, err = _run(capsys, "regressor", "two_link")
    assert code == 2
    assert err.strip() == "rledctl: error: /some/arm.urdf: Permission denied"


def test_unexpected_exception_is_an_internal_error_and_debug_reraises(capsys, monkeypatch):
    import rledctl.model.robot

    def boom(*a, **k):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(rledctl.model.robot, "load_robot", boom)
    code, _, err = _run(capsys, "regressor", "two_link")
    assert code == 1
    assert err.strip() == (
        "rledctl: internal error: ZeroDivisionError: boom (run with --debug for the traceback)"
    )
    for argv in (["--debug", "regressor", "two_link"], ["regressor", "two_link", "--debug"]):
        with pytest.raises(ZeroDivisionError):
            main(argv)


@pytest.mark.parametrize("samples", ["-3", "0", "many"])
def test_non_positive_or_non_integer_check_samples_are_rejected_by_argparse(capsys, samples):
    code, out, err = _run(capsys, "regressor", "two_link", "--check-samples", samples)
    assert code == 2
    assert out == ""
    assert "--check-samples" in err and "usage:" in err


def test_missing_subcommand_is_a_usage_error(capsys):
    code, _, err = _run(capsys)
    assert code == 2 and "usage:" in err


def test_cache_info_and_clear_work_on_the_configured_cache(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path))
    (tmp_path / "rledctl_phi_a_0123.so").write_bytes(b"\0" * 2048)
    (tmp_path / "keep.txt").write_text("not ours")
    code, out, _ = _run(capsys, "cache", "info", "--json")
    assert code == 0
    info = json.loads(out)
    assert info["cache_dir"] == str(tmp_path) and info["kinds"]["compiled"]["entries"] == 1
    assert info["bytes"] == 2048
    code, out, _ = _run(capsys, "cache", "clear")
    assert code == 0 and "removed 1 file(s)" in out
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]
    code, out, _ = _run(capsys, "cache", "info")
    assert code == 0 and "0 file(s), 0 MB" in out


@pytest.mark.slow  # its compile rows build two libraries in a fresh cache on every run
def test_bench_quick_json_on_two_link_reports_ratios(capsys):
    # (how long it takes is the bench's own wall_time_s, not an assertion: a cold
    # code-generation cache compiles its libraries first)
    code, out, err = _run(capsys, "bench", "--json", "--robots", "two_link")  # quick: default
    assert code == 0, err
    result = json.loads(out)
    assert {"machine", "settings", "results", "goals_met", "wall_time_s"} <= set(result)
    assert result["wall_time_s"] > 0 and result["settings"]["samples"] < 1000
    assert result["settings"]["quick"] and not result["settings"]["full"]
    assert {"cpu", "cores", "python", "pinocchio", "casadi"} <= set(result["machine"])
    rows = {(r["benchmark"], r["unit"]) for r in result["results"]}
    assert ("derivation", "s") in rows
    assert ("phi_a_vs_pinocchio", "ratio") in rows
    assert ("compile", "ratio") in rows
    accuracy = {r["unit"]: r for r in result["results"] if r["benchmark"] == "integration_accuracy"}
    assert set(accuracy) == {"rad", "A"} and all(r["met"] for r in accuracy.values()), accuracy
    ratio = next(r for r in result["results"] if r["benchmark"] == "phi_a_vs_pinocchio")
    assert ratio["value"] > 0 and ratio["details"]["phi_a_us"] > 0
    assert ratio["details"]["pinocchio_us"] > 0


def test_bench_full_and_quick_exclude_each_other(capsys):
    code, _, err = _run(capsys, "bench", "--full", "--quick")
    assert code == 2 and "not allowed with argument" in err


def test_installed_console_script_lists_the_robots():
    script = Path(sys.executable).with_name("rledctl")
    if not script.is_file():
        pytest.skip(f"no console script next to {sys.executable}")
    proc = subprocess.run([str(script), "robots"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "two_link" in proc.stdout and "panda" in proc.stdout
