"""Reliability (issue 13): nothing silently wrong, nothing lost, sweeps that never reuse stale
results. One fixture per class of fault, each written here in tmp_path: the error is one
line naming the file, the exit code is non-zero, nothing is half-written."""

from __future__ import annotations

import http.server
import json
import os
import signal
import socketserver
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from rledctl import load_robot
from rledctl.cli.main import main
from rledctl.errors import ConfigError, ModelError
from rledctl.model.actuators import load_actuators
from rledctl.sim.results import SimResult, check_writable_result_dir
from rledctl.sim.scenario import load_scenario
from rledctl.yamlio import MAX_BYTES, excerpt, loads, read_yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
ACTUATORS = (CONFIGS / "two_link_actuators.yaml").read_text()
SCENARIO = (CONFIGS / "two_link_paper.yaml").read_text()


def _one_error_line(capsys_or_fd) -> str:
    err = capsys_or_fd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rledctl: error: "), err
    assert "internal error" not in err[0] and "Traceback" not in err[0]
    return err[0]


def _scenario(tmp_path: Path, text: str | None = None, name: str = "s.yaml", **replace) -> Path:
    """The paper scenario in tmp_path with its actuator file beside it; ``replace`` edits
    text (old → new, given as {"old": "new"} through keyword-safe names)."""
    (tmp_path / "two_link_actuators.yaml").write_text(ACTUATORS)
    text = SCENARIO if text is None else text
    for old, new in replace.get("edits", {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text)
    return path


# --- YAML: bounded, alias-safe, strict --------------------------------------------------------


def _laughs(levels: int = 9, width: int = 9) -> str:
    """A YAML alias bomb: ``width ** levels`` expanded values in a few hundred bytes."""
    lines = [f"l0: &l0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("where", ["actuator value", "trajectory offset"])
def test_an_alias_bomb_is_refused_at_once(tmp_path, robot_two_link, where, capsys):
    bomb = _laughs()
    assert len(bomb) < 1000
    if where == "actuator value":
        path = tmp_path / "act.yaml"
        path.write_text(bomb + ACTUATORS.replace("L: 1.0e-3     # true", "L: *l8     # true", 1))
        t0 = time.perf_counter()
        with pytest.raises(ConfigError, match="alias") as err:
            load_actuators(path, robot_two_link)
    else:
        path = _scenario(tmp_path, bomb + SCENARIO, edits={"offset: [0.5, 0.25]": "offset: *l8"})
        t0 = time.perf_counter()
        with pytest.raises(ConfigError, match="alias") as err:
            load_scenario(path)
    elapsed = time.perf_counter() - t0
    assert elapsed < 0.5, elapsed  # measured: ~1 ms
    msg = str(err.value)
    assert msg.startswith(str(path)) and "\n" not in msg and len(msg) < 300
    if where == "trajectory offset":
        assert main(["simulate", str(path)]) == 2
        _one_error_line(capsys)


def test_recursive_aliases_and_deep_nesting_are_one_line():
    for text in ("a: &a [1, *a]\n", "a: &a {b: *a}\n", "a: " + "[" * 3000 + "]" * 3000):
        with pytest.raises(ConfigError) as err:
            loads(text, "x.yaml")
        assert str(err.value).startswith("x.yaml: ") and "\n" not in str(err.value)


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path, capsys):
    path = tmp_path / "big.yaml"
    with path.open("w") as fh:  # 3 MB: past the 1 MB limit
        fh.write("joints:\n")
        fh.write("  # padding\n" * (3 * MAX_BYTES // 12))
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"big.yaml: 3(\.\d+)? MB is too large") as err:
        read_yaml(path, "file")
    assert time.perf_counter() - t0 < 0.1 and "\n" not in str(err.value)
    assert main(["simulate", "two_link", str(path)]) == 2
    assert "too large" in _one_error_line(capsys)


def test_duplicate_keys_are_errors_naming_key_and_lines(tmp_path, robot_two_link, capsys):
    twice = ACTUATORS + "\n  joint1:\n    L: 2.0e-3\n    R: 1.0\n    KN: 1.0\n    J: 0.5\n"
    path = tmp_path / "act.yaml"
    path.write_text(twice)
    with pytest.raises(ConfigError, match=r"line \d+: duplicate key 'joint1' \(first at line \d+"):
        load_actuators(path, robot_two_link)
    field_twice = tmp_path / "field.yaml"
    field_twice.write_text("joints:\n  joint1: {L: 1.0e-3, R: 1.0, R: 2.0, KN: 1, J: 0.5}\n")
    with pytest.raises(ConfigError, match="duplicate key 'R'"):
        load_actuators(field_twice, robot_two_link)
    scenario = _scenario(tmp_path, SCENARIO + "\nname: another\n")
    assert main(["simulate", str(scenario)]) == 2
    assert "duplicate key 'name'" in _one_error_line(capsys)
    # a merge key's explicit override is not a duplicate
    assert loads("base: &b {k: 1}\nc:\n  <<: *b\n  k: 2\n")["c"] == {"k": 2}


def test_a_file_that_is_not_utf8_is_one_line(tmp_path, capsys):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1.yaml: not UTF-8 text \(byte 0xe9"):
        read_yaml(path)
    assert main(["check", str(path)]) == 2
    _one_error_line(capsys)
    csv = tmp_path / "traj.csv"
    csv.write_bytes("t,q1,q2\n0,0,0\n1,0.1,caf\xe9\n".encode("latin-1"))
    actuators = tmp_path / "two_link_actuators.yaml"
    actuators.write_text(ACTUATORS)
    code = main(
        ["simulate", "two_link", str(actuators), "--trajectory", str(csv), "--no-check"]
        + ["--out", str(tmp_path / "o")]
    )
    assert code == 2 and "traj.csv: not UTF-8 text" in _one_error_line(capsys)
    assert not (tmp_path / "o").exists()


def test_error_messages_quote_short_excerpts():
    assert len(excerpt(list(range(10**6)))) <= 60
    assert len(excerpt("x" * 10_000)) <= 60
    nested: list = []
    nested.append(nested)
    assert excerpt(nested) == "[[[...]]]"


# --- URDF: the parser's own output folded into the one line ----------------------------------


def test_the_cli_shows_one_line_and_no_parser_output_for_a_urdf_pinocchio_refuses(tmp_path, capfd):
    urdf = (ROOT / "robots" / "two_link" / "two_link.urdf").read_text()
    limit = '<limit lower="-3.14159" upper="3.14159" velocity="10" effort="100"/>'
    path = tmp_path / "nolimit.urdf"
    path.write_text(urdf.replace(limit, "", 1))  # urdfdom: a revolute joint needs limits
    assert main(["regressor", str(path)]) == 2
    captured = capfd.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "does not specify limits" in err[0], err
    assert "model.cpp" not in captured.err and captured.out == ""


def test_a_kinematic_loop_no_longer_crashes_the_process(tmp_path):
    urdf = (ROOT / "robots" / "two_link" / "two_link.urdf").read_text()
    loop = '<joint name="back" type="fixed"><parent link="link2"/><child link="link1"/></joint>'
    path = tmp_path / "loop.urdf"
    path.write_text(urdf.replace("</robot>", loop + "</robot>"))
    code = subprocess.run(
        [sys.executable, "-m", "rledctl.cli.main", "regressor", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert code.returncode == 2, code  # was a segmentation fault inside urdfdom
    assert code.stderr.count("\n") == 1 and "a URDF is a tree" in code.stderr


# --- scenarios: physically meaningful, bounded runs -----------------------------------------


@pytest.mark.parametrize(
    ("edits", "expected"),
    [
        ({"Ts: 1.0e-4": "Ts: 30.0"}, r"simulation: Ts = 30 s is longer than duration = 20 s"),
        ({"duration: 20.0": "duration: .inf"}, r"simulation.duration: Input should be a finite"),
        ({"duration: 20.0": "duration: 1.0e+12"}, r"duration / Ts = 1e\+16 samples, more than"),
        ({"Ts: 1.0e-4": "Ts: 1.0e-13"}, r"duration / Ts = 2e\+14 samples"),
        (
            {"frame: tool}": "frame: tool, offset: [0, .nan, 0]}"},
            r"plant.payload.offset.1: .*finite",
        ),
        ({"mass: 0.2, frame": "mass: 1.0e+30, frame"}, r"plant.payload.mass: .*less than or equal"),
        (
            {
                "max_velocity: 100.0 ": "max_velocity: 100.0\n"
                "measurement: {current_noise_std: .inf}\n#"
            },
            r"measurement.current_noise_std: .*finite",
        ),
    ],
    ids=[
        "Ts>duration",
        "inf-duration",
        "1e16-samples",
        "tiny-Ts",
        "nan-offset",
        "1e30-kg",
        "inf-noise",
    ],
)
def test_unrunnable_scenarios_are_one_line_before_anything_runs(
    tmp_path, edits, expected, capsys, monkeypatch
):
    import rledctl.sim.run

    path = _scenario(tmp_path, edits=edits)
    with pytest.raises(ConfigError, match=expected) as err:
        load_scenario(path)
    assert str(err.value).startswith(str(path)) and "\n" not in str(err.value)
    monkeypatch.setattr(rledctl.sim.run, "simulate", _must_not_run)
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out)]) == 2
    _one_error_line(capsys)
    assert not out.exists()


def _must_not_run(*args, **kwargs):
    raise AssertionError("simulated although the input was refused")


# --- results: atomic, protected, checked on load ----------------------------------------------


def _result(value: float = 0.0, n: int = 50) -> SimResult:
    t = np.linspace(0.0, 1.0, n)
    q = np.column_stack([np.sin(t), np.cos(t)]) + value
    return SimResult(
        t=t, q=q, q_des=q, I=q, I_des=q, u=q, joint_names=("a", "b"), info={"status": "ok"}
    )


def _snapshot(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def test_an_interrupted_save_leaves_the_old_result_whole(tmp_path, monkeypatch):
    """Ctrl-C while the data is written (step 1 of SimResult.save): the old result, whole."""
    out = _result(0.0).save(tmp_path / "run")
    before = _snapshot(out)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", interrupted)  # Ctrl-C while results.npz is written
    with pytest.raises(KeyboardInterrupt):
        _result(1.0).save(out)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no partial directory left
    np.testing.assert_array_equal(SimResult.load(out).q, _result(0.0).q)


def test_a_save_interrupted_after_its_data_leaves_the_new_data_loadable(tmp_path, monkeypatch):
    """Ctrl-C while signals.csv is written (step 2): the new run's data is in place and
    loadable, without the CSV; no temporary directory is left."""
    out = _result(0.0).save(tmp_path / "run")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savetxt", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _result(1.0).save(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert not (out / "signals.csv").exists()
    np.testing.assert_array_equal(SimResult.load(out).q, _result(1.0).q)


def test_load_refuses_incomplete_or_mixed_directories(tmp_path):
    cases = {
        "no manifest": lambda d: (d / "manifest.json").unlink(),
        "truncated csv": lambda d: (d / "signals.csv").write_text("t,q_a\n0,"),
        "replaced npz": lambda d: (d / "results.npz").write_bytes(
            (tmp_path / "other" / "results.npz").read_bytes()
        ),
        "stray figure": lambda d: (d / "fig1_tracking_error_joint1.png").write_bytes(b"old"),
        "missing file": lambda d: (d / "metrics.json").unlink(),
    }
    _result(5.0).save(tmp_path / "other")
    for name, damage in cases.items():
        out = _result(0.0).save(tmp_path / name.replace(" ", "_"))
        damage(out)
        with pytest.raises(ConfigError) as err:
            SimResult.load(out)
        msg = str(err.value)
        assert str(out) in msg and "\n" not in msg, (name, msg)


def test_save_never_replaces_a_directory_that_is_not_a_result(tmp_path):
    notes = tmp_path / "mine"
    notes.mkdir()
    (notes / "notes.txt").write_text("keep me")
    with pytest.raises(ConfigError, match="not a saved result"):
        _result().save(notes)
    assert (notes / "notes.txt").read_text() == "keep me"
    with pytest.raises(ConfigError, match="not a directory"):
        _result().save(notes / "notes.txt")


def test_cli_out_is_protected_and_checked_before_simulating(tmp_path, capsys, monkeypatch):
    import rledctl.sim.run

    scenario = _scenario(tmp_path, edits={"duration: 20.0": "duration: 0.02"})
    out = tmp_path / "out"
    base = ["simulate", str(scenario), "--no-check", "--out", str(out)]
    assert main(base) == 0
    capsys.readouterr()
    before = _snapshot(out)
    assert any(name.endswith(".png") for name in before)
    real_simulate = rledctl.sim.run.simulate
    monkeypatch.setattr(rledctl.sim.run, "simulate", _must_not_run)
    assert main(base) == 2  # refused before the run: the old result stays
    assert "--force" in _one_error_line(capsys)
    assert _snapshot(out) == before
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main([*base[:-1], str(blocker / "sub")]) == 2
    assert "is not a directory" in _one_error_line(capsys)
    # --force replaces the whole result: no figure of the old run beside the new data
    monkeypatch.setattr(rledctl.sim.run, "simulate", real_simulate)
    assert main([*base, "--force", "--no-figures"]) == 0
    assert not any(p.suffix == ".png" for p in out.iterdir())
    SimResult.load(out)


def test_two_scenarios_with_one_name_do_not_share_a_result_silently(tmp_path, capsys, monkeypatch):
    first = _scenario(tmp_path, edits={"duration: 20.0": "duration: 0.02"}, name="a.yaml")
    second = _scenario(tmp_path, edits={"duration: 20.0": "duration: 0.03"}, name="b.yaml")
    monkeypatch.chdir(tmp_path)  # default out/simulate/<name>
    assert main(["simulate", str(first), "--no-check", "--no-figures"]) == 0
    capsys.readouterr()
    assert main(["simulate", str(second), "--no-check", "--no-figures"]) == 2
    assert "out/simulate/two_link_paper: a saved result" in _one_error_line(capsys)
    saved = SimResult.load(tmp_path / "out" / "simulate" / "two_link_paper")
    assert saved.t[-1] == pytest.approx(0.02)


def test_check_writable_result_dir_accepts_new_and_empty_directories(tmp_path):
    assert check_writable_result_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert check_writable_result_dir(tmp_path) == tmp_path  # empty
    with pytest.raises(ConfigError, match="--force"):
        check_writable_result_dir(_result().save(tmp_path / "r"))
    assert check_writable_result_dir(tmp_path / "r", force=True) == tmp_path / "r"


# --- sweeps: stale results never reused, failures reported -----------------------------------

SWEEP = """
name: rel
base: base.yaml
sampling: grid
duration: 0.02
backend: python
axes:
  controller.gains.kappa: [6, 8]
  simulation.max_current: [1.0, 1.0e4]
"""


def _sweep_dir(tmp_path: Path, sweep: str = SWEEP) -> Path:
    (tmp_path / "two_link_actuators.yaml").write_text(ACTUATORS)
    (tmp_path / "base.yaml").write_text(SCENARIO)
    path = tmp_path / "sweep.yaml"
    path.write_text(sweep)
    return path


def test_a_changed_input_file_reruns_its_points_and_says_why(tmp_path, dask_cluster, capsys):
    from rledctl.studies.sweep import run_sweep
    from rledctl.studies.sweep_file import load_sweep

    address = dask_cluster.scheduler_address  # conftest.py: the session's two workers
    path = _sweep_dir(tmp_path)
    out = tmp_path / "out"
    first = run_sweep(load_sweep(path), out, scheduler=address, progress=False)
    assert (first.ran, first.reused, first.rerun) == (4, 0, {})
    again = run_sweep(load_sweep(path), out, scheduler=address, progress=False)
    assert (again.ran, again.reused) == (0, 4)
    # the true resistance of joint 1 changes: every point depends on it
    act = tmp_path / "two_link_actuators.yaml"
    act.write_text(ACTUATORS.replace("R: 1.0        # true", "R: 1.2        # true", 1))
    code = main(["sweep", str(path), "--out", str(out), "--scheduler", address])
    assert code == 3  # the two max_current = 1 A points diverge (a result, not a failure)
    captured = capsys.readouterr()
    assert "(4 run, 0 reused)" in captured.out
    assert "reran 4 finished point(s): changed: two_link_actuators.yaml (4)" in captured.out
    assert captured.err.strip().splitlines() == [
        line for line in captured.err.strip().splitlines() if line.startswith("rledctl: ")
    ]
    assert "2 row(s) failed: 2 diverged" in captured.err and "Traceback" not in captured.err
    rerun = run_sweep(load_sweep(path), out, scheduler=address, progress=False)
    assert (rerun.ran, rerun.reused) == (0, 4)
    ok_before = [r for r in first if r["status"] == "ok"]
    ok_after = [r for r in rerun if r["status"] == "ok"]
    assert [r["key"] for r in ok_before] != [r["key"] for r in ok_after]
    assert ok_before[0]["rms_last_quarter_max"] != ok_after[0]["rms_last_quarter_max"]


def test_inputs_cover_urdf_actuators_csv_and_version(tmp_path):
    from rledctl import __version__

    urdf = tmp_path / "arm.urdf"
    urdf.write_text((ROOT / "robots" / "two_link" / "two_link.urdf").read_text())
    csv = tmp_path / "wp.csv"
    t = np.linspace(0, 1, 12)
    csv.write_text("t,q1,q2\n" + "".join(f"{x},{0.1 * x},{-0.1 * x}\n" for x in t))
    text = SCENARIO.replace("robot: two_link", "robot: arm.urdf")
    path = _scenario(tmp_path, text)
    scenario = load_scenario(path).with_updates(trajectory={"type": "csv", "path": "wp.csv"})
    inputs = scenario.inputs()
    names = {Path(k).name for k in inputs}
    assert {"arm.urdf", "two_link_actuators.yaml", "wp.csv", "rledctl"} <= names
    assert inputs["rledctl"] == __version__
    csv.write_text(csv.read_text() + "1.5,0.2,-0.2\n")
    assert scenario.inputs()[str(csv)] != inputs[str(csv)]


def test_a_point_that_cannot_run_exits_4_and_keeps_dask_out_of_the_terminal(
    tmp_path, dask_cluster, capfd
):
    bad = SWEEP.replace(
        "  simulation.max_current: [1.0, 1.0e4]\n",
        "  simulation.max_current: [1.0e4]\n"
        "  plant.friction.viscous: [[0.1, 0.1], [0.1, 0.1, 0.1]]\n",
    )
    path = _sweep_dir(tmp_path, bad)
    out = tmp_path / "out"
    address = dask_cluster.scheduler_address
    code = main(["sweep", str(path), "--out", str(out), "--scheduler", address])
    captured = capfd.readouterr()
    assert code == 4, captured.err
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "2 row(s) failed: 2 could not run" in err[0], err
    assert "expected 2 values" in err[0] and "Traceback" not in captured.err
    assert (out / "sweep.log").is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"]["error"] == 2


class _QuietHTTP(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # the server is the test's, its log is not rledctl's
        pass


def test_scheduler_address_that_is_not_a_dask_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    import rledctl.studies.dask_cluster

    # the silence after which the peer is asked in HTTP: 2 s for a remote scheduler; an HTTP
    # server never speaks first, so a quarter of a second tells the same here
    monkeypatch.setattr(rledctl.studies.dask_cluster, "HANDSHAKE_QUIET", 0.25)
    server = socketserver.TCPServer(("127.0.0.1", 0), _QuietHTTP)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        path = _sweep_dir(tmp_path)
        t0 = time.perf_counter()
        address = f"tcp://127.0.0.1:{server.server_address[1]}"
        code = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", address])
        elapsed = time.perf_counter() - t0
    finally:
        server.shutdown()
        server.server_close()
    assert code == 2 and elapsed < 10, elapsed  # measured: ~0.3 s (was: a hang)
    assert "an HTTP server (the dashboard?), not a Dask scheduler" in _one_error_line(capsys)
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        closed_port = s.getsockname()[1]
    assert main(["sweep", str(path), "--scheduler", f"127.0.0.1:{closed_port}"]) == 2
    assert "cannot connect" in _one_error_line(capsys)


@pytest.mark.parametrize(
    ("address", "said"),
    [
        ("udp://127.0.0.1:9", "'udp' is not a Dask transport"),
        ("tls://127.0.0.1:9", "Dask's 'tls' transport needs its configuration"),
        ("tcp://127.0.0.1:{closed}", "cannot connect"),
    ],
)
def test_a_scheduler_that_cannot_serve_is_one_line_and_leaves_nothing(
    tmp_path, capsys, address, said
):
    """issue 31: udp:// was `internal error: ValueError` (exit 1) and tls:// `internal error:
    TypeError`, both leaving OUT/sweep.log; a refused tcp port left an empty OUT."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        closed = s.getsockname()[1]
    address = address.format(closed=closed)
    path = _sweep_dir(tmp_path)
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--scheduler", address]) == 2
    line = _one_error_line(capsys)
    assert f"--scheduler {address}: " in line and said in line, line
    assert not out.exists(), sorted(p.name for p in out.iterdir())


#: 8 points of 0.1 s (python backend: ~0.25 s of work each): long enough for the kill and
#: the interrupt to land while points are pending, short enough to be cheap.
CHAOS = """
name: chaos
base: base.yaml
sampling: grid
duration: 0.1
backend: python
axes:
  controller.gains.kappa: [5, 6, 7, 8]
  plant.inertia_scale: [0.9, 1.1]
"""

_CLIENT = """
import sys
from rledctl.studies.sweep import run_sweep
from rledctl.studies.sweep_file import load_sweep
run_sweep(load_sweep(sys.argv[1]), sys.argv[2], scheduler=sys.argv[3], progress=False)
"""


@pytest.mark.slow  # its own cluster, a killed worker's restart and a resumed sweep: ~4 s
def test_chaos_a_killed_worker_and_an_interrupted_client_lose_nothing(
    tmp_path, dask_cluster, dask_forkserver
):
    """Bounded (loopback, 8 points of 0.1 s, on a cluster of its own: a worker of it is
    killed): kill one worker after the first finished run, interrupt the client after the
    third; resuming gives every point once, with metrics equal to an uninterrupted sweep's
    (run on the session's cluster)."""
    import dask
    from distributed import Client, LocalCluster

    from rledctl.studies.sweep import RUNS_FILE, run_sweep
    from rledctl.studies.sweep_file import load_sweep

    path = _sweep_dir(tmp_path, CHAOS)
    shared = dask_cluster.scheduler_address
    reference = run_sweep(load_sweep(path), tmp_path / "ref", scheduler=shared, progress=False)
    assert reference.ran == 8

    out = tmp_path / "chaos"
    runs = out / RUNS_FILE
    with (
        dask.config.set(dask_forkserver),  # the killed worker's restart too: forked
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",  # no dashboard without bokeh; a free port for its HTTP
        ) as cluster,
    ):
        address = cluster.scheduler_address
        with Client(address, timeout=10) as c:
            pids = c.run(os.getpid)  # asked before the sweep: the kill below is immediate
        proc = subprocess.Popen([sys.executable, "-c", _CLIENT, str(path), str(out), address])
        killed = False
        try:
            deadline = time.monotonic() + 45
            while time.monotonic() < deadline and proc.poll() is None:
                done = len(runs.read_text().splitlines()) if runs.is_file() else 0
                if done >= 1 and not killed:
                    os.kill(next(iter(pids.values())), signal.SIGKILL)
                    killed = True
                if done >= 3:
                    proc.send_signal(signal.SIGINT)
                    break
                time.sleep(0.05)
            proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert killed
        stored = [json.loads(line) for line in runs.read_text().splitlines() if line.strip()]
        assert 1 <= len(stored) <= 8

        resumed = run_sweep(load_sweep(path), out, scheduler=address, progress=False)
    keys = [r["key"] for r in resumed]
    assert len(keys) == len(set(keys)) == 8
    assert resumed.reused == len({r["key"] for r in stored}) and resumed.ran == 8 - resumed.reused
    lines = [json.loads(line) for line in runs.read_text().splitlines() if line.strip()]
    assert len({r["key"] for r in lines}) == len(lines) == 8  # every point stored once

    def metrics(table):
        return {r["key"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in table}

    assert metrics(resumed) == metrics(reference)


@pytest.fixture(scope="module")
def robot_two_link():
    return load_robot("two_link")


def test_bad_urdf_faults_are_model_errors_not_divergence(tmp_path):
    """The issue's class 3 at the API: these ran and 'diverged' (or segfaulted) before."""
    urdf = (ROOT / "robots" / "two_link" / "two_link.urdf").read_text()
    faults = {
        "inverted limits": ('lower="-3.14159" upper="3.14159"', 'lower="2" upper="-2"'),
        "zero axis": ('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>'),
        "huge mass": ('<mass value="1.0"/>', '<mass value="1e300"/>'),
        # a positive-definite inertia that only breaks the triangle inequality loads with
        # one warning since issue 20 (tests/test_robot_files.py); a negative moment cannot
        "negative moment": (
            'iyy="0.0209333" iyz="0" izz="0.0209333"',
            'iyy="-0.0002" iyz="0" izz="0.0209333"',
        ),
    }
    for name, (old, new) in faults.items():
        path = tmp_path / f"{name.replace(' ', '_')}.urdf"
        path.write_text(urdf.replace(old, new, 1))
        with pytest.raises(ModelError) as err:
            load_robot(path)
        assert str(err.value).startswith(str(path)) and "\n" not in str(err.value), name


# --- payload frames: refused at build, naming the file and key ---------------------------------


@pytest.mark.parametrize(
    ("added", "key"),
    [
        ("uncertainty:\n  payload: {mass: [0, 1], frame: no_such_frame}\n", "uncertainty.payload"),
        (None, "plant.payload"),
    ],
    ids=["uncertainty", "plant"],
)
@pytest.mark.parametrize("command", ["simulate", "check"])
def test_a_payload_frame_the_robot_lacks_is_refused_at_build_naming_file_and_key(
    tmp_path, capsys, added, key, command
):
    """issue 31: ``uncertainty.payload.frame: no_such_frame`` ran under ``simulate`` (exit 0)
    and ``check`` refused it without the file or key (a plant payload's too)."""
    if added is None:
        path = _scenario(tmp_path, edits={"frame: tool}": "frame: no_such_frame}"})
    else:
        path = _scenario(tmp_path, SCENARIO + added)
    out = tmp_path / "o"
    args = [command, str(path)]
    if command == "simulate":
        args += ["--duration", "0.01", "--no-check", "--no-figures", "--out", str(out)]
    assert main(args) == 2
    line = _one_error_line(capsys)
    assert line.startswith(f"rledctl: error: {path}: {key}.frame: 'no_such_frame' is not a "), line
    assert "(frames: base_link, " in line
    assert not out.exists()
