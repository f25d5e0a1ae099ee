"""rledctl.export: a scenario's law as dependency-free C, built by its own Makefile with
gcc -Werror, driven through ctypes inside the python backend's loop (the python plant) and
compared with the compiled backend's log at every sample.

Measured here (Ts = 1e-4 s, when the plant took two RK4 substeps per sample; relative =
max|Δu| / max|u|; with the grouped exponential RK4 the paper case gives 5.2e-8, ur5 2.2e-13):

- the C law on the compiled backend's logged (q, I) (open loop, main.c and ctypes): u
  identical to the last bit (the same SX graph, the same generated arithmetic);
- closed loop, paper case with sgn(Ĩ), 1 s: 1.6e-8 (the relay amplifies the ABA round-off
  of the two plants, as between the two backends: docs/architecture.md);
- closed loop with a boundary layer: paper gains ε = 25 A, 1 s: ~4e-14; ur5 (gains: auto,
  ε = 10 A), 0.3 s: ~1e-13; panda (gains: auto, ε = 10 A), 0.2 s: ~6e-14; su1995 and a
  law registered here: ≤ 1e-13.
"""

from __future__ import annotations

import ctypes
import json
import math
import re
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from law_files import voltage_law

from rledctl.cli.main import main
from rledctl.control import Law, register_law
from rledctl.errors import ConfigError, RledError
from rledctl.export import Artefact, export_controller, trace_law, verify
from rledctl.sim.compiled import run_compiled
from rledctl.sim.scenario import load_scenario

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _scenario(name: str, **sections):
    return load_scenario(CONFIGS / f"{name}.yaml").with_updates(**sections)


def _paper_gains(**extra):
    return {**load_scenario(CONFIGS / "two_link_paper.yaml").spec.controller.gains, **extra}


def _auto(eps: float):
    return {"name": "hybrid", "gains": {"auto": True, "boundary_layer": eps}}


def _verified_header(sc, out: Path, name: str, **options) -> str:
    """Export ``sc`` into ``out`` and verify it (agreement to round-off, 1e-12 relative);
    the text of its ``<name>_controller.h``."""
    rep = verify(sc, out, name=name, **options)
    assert rep.status == "ok" and rep.rel_du <= 1e-12, rep.format()
    return (out / f"{name}_controller.h").read_text()


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The paper case (sgn) exported and built, and its scenario."""
    sc = _scenario("two_link_paper")
    art = export_controller(sc, tmp_path_factory.mktemp("paper") / "c", timing=False)
    return sc, art


# --------------------------------------------------------------------------- agreement


def test_paper_case_with_sgn_matches_the_compiled_backend_over_1_s(paper):
    sc, art = paper
    assert art.built and art.shared_library.is_file() and art.static_library.is_file()
    # exported with timing=False: neither timed nor its stack measured (the CLI's export is)
    assert art.timing is None and "stack" not in art.manifest
    assert "Timing and stack not measured at export" in (art.out_dir / "README.md").read_text()
    rep = verify(sc, artefact=art, duration=1.0)
    assert rep.status == "ok" and rep.steps == 10000 and rep.mode == "step"
    assert rep.rel_du < 1e-6, rep.format()  # measured 1.6e-8 (relay growth of round-off)


@pytest.mark.parametrize(
    ("config", "controller", "duration"),
    [
        pytest.param(  # 1 s of the python floor run: the slow set (ur5, panda cover it here)
            "two_link_paper",
            {"name": "hybrid", "gains": _paper_gains(boundary_layer=25.0)},
            1.0,
            marks=pytest.mark.slow,
        ),
        ("ur5", _auto(10.0), 0.3),
        ("panda", _auto(10.0), 0.2),
    ],
    ids=["paper", "ur5", "panda"],
)
def test_boundary_layer_matches_the_compiled_backend_to_round_off(
    config, controller, duration, tmp_path
):
    sc = _scenario(config, controller=controller)
    rep = verify(sc, tmp_path / "c", duration=duration)
    assert rep.status == "ok", rep.format()
    assert rep.tolerance == 1e-12
    # round-off: 1e-12 relative, or no more than the loop's own round-off floor (the other
    # backend's distance; panda's auto gains since issue 21: 4.35e-11 V = the floor, 1.13e-12)
    assert rep.rel_du <= 1e-12 or rep.max_abs_du <= 1.01 * rep.floor_du, rep.format()
    assert rep.max_abs_dq < 1e-12, rep.format()


def test_verify_fails_on_a_wrong_c_law_and_says_where(tmp_path):
    """A C law that scales joint 1's voltage by 1 + 1e-4 (an edit of the generated
    <name>_law.c, rebuilt) fails the open loop at once: verify is FAILED only when the C
    is wrong, and a wrong C is FAILED."""
    from rledctl.export.build import build_artefact

    sc = _scenario("two_link_practical")
    art = export_controller(sc, tmp_path / "c", timing=False)
    good = verify(sc, artefact=art, duration=0.05)
    assert good.ok and good.open_loop_bitwise, good.format()
    law_c = art.out_dir / f"{art.name}_law.c"
    text = law_c.read_text()
    m = re.search(r"if \(res\[0\]!=0\) res\[0\]\[0\]=(a\d+);", text)
    assert m, "the generated law writes u[0] from a temporary"
    law_c.write_text(
        text.replace(m.group(0), m.group(0).replace(m.group(1), f"1.0001*{m.group(1)}"))
    )
    build_artefact(art.out_dir, art.name)
    bad = verify(sc, artefact=art, duration=0.05)
    assert not bad.ok and not bad.open_loop_bitwise
    assert 5e-5 < bad.open_loop_rel_du < 2e-4, bad.format()  # the injected 1e-4 of u_1
    assert "FAILED" in bad.format() and "open loop" in bad.format()


def test_verify_judges_a_relay_loop_against_its_own_round_off_floor(paper):
    """With sgn(Ĩ) the closed loop is compared up to the first relay flip and against the
    python backend's own distance to the compiled one (two correct implementations)."""
    sc, art = paper
    rep = verify(sc, artefact=art, duration=0.3)
    assert rep.ok, rep.format()
    assert rep.open_loop_bitwise and rep.open_loop_rel_du == 0.0
    assert 0 < rep.floor_du < 1e-3 and rep.bound_du >= rep.tolerance * rep.scale_u
    if rep.relay_flip_t is None:
        assert rep.compared_steps == rep.steps + 1
    else:
        assert 0 < rep.relay_flip_t < 0.3 and rep.compared_steps < rep.steps + 1
    assert rep.max_abs_du <= rep.bound_du


def test_the_c_law_on_logged_measurements_reproduces_u_bit_for_bit(paper):
    """Open loop through ctypes, both variants: the C is the compiled backend's law."""
    sc, art = paper
    setup = sc.with_updates(simulation={"duration": 0.1, "log_every": 1}).build()
    res = run_compiled(setup, progress=False)
    ctl = art.load()
    refs = setup.trajectory.evaluate(res.t)
    u_step, u_ref = np.empty_like(res.u), np.empty_like(res.u)
    for k in range(len(res.t)):
        ref = tuple(r[k] for r in refs)
        if k == 0:
            u_step[k] = ctl.init(res.q[k], res.I[k])
        else:
            u_step[k] = ctl.step(k, res.q[k], res.I[k])
    for k in range(len(res.t)):
        ref = tuple(r[k] for r in refs)
        u_ref[k] = (
            ctl.init_ref(res.q[k], res.I[k], ref)
            if k == 0
            else ctl.step_ref(res.q[k], res.I[k], ref)
        )
    np.testing.assert_array_equal(u_step, res.u)
    np.testing.assert_array_equal(u_ref, res.u)
    np.testing.assert_array_equal(ctl.alpha_hat(), res.alpha_hat[-1])
    np.testing.assert_array_equal(ctl.delta_hat(), res.delta_hat[-1])
    np.testing.assert_array_equal(ctl.current_demand(), res.I_des[-1])


def test_example_main_reproduces_the_logged_u_from_a_csv(paper, tmp_path):
    sc, art = paper
    setup = sc.with_updates(simulation={"duration": 0.2, "log_every": 1}).build()
    res = run_compiled(setup, progress=False)
    n = setup.plant.n
    header = ",".join([f"q{i}" for i in range(n)] + [f"I{i}" for i in range(n)])
    rows = [",".join(f"{v:.17g}" for v in row) for row in np.hstack([res.q, res.I])]
    csv = tmp_path / "samples.csv"
    csv.write_text("# logged by the compiled backend\n" + header + "\n" + "\n".join(rows) + "\n")
    with csv.open() as fh:
        out = subprocess.run(
            [str(art.example)], stdin=fh, capture_output=True, text=True, check=True
        ).stdout.splitlines()
    assert out[0] == "u_joint1,u_joint2"
    u = np.array([[float(v) for v in line.split(",")] for line in out[1:]])
    assert u.shape == res.u.shape
    rel = float(np.max(np.abs(u - res.u)) / np.max(np.abs(res.u)))
    assert rel <= 1e-12, rel  # measured 0: %.17g round-trips
    # --ref: the reference given as columns, the same u
    refs = setup.trajectory.evaluate(res.t)
    data = np.hstack([res.q, res.I, *refs])
    csv_ref = tmp_path / "samples_ref.csv"
    csv_ref.write_text("\n".join(",".join(f"{v:.17g}" for v in row) for row in data) + "\n")
    with csv_ref.open() as fh:
        out = subprocess.run(
            [str(art.example), "--ref"], stdin=fh, capture_output=True, text=True, check=True
        ).stdout.splitlines()
    u_ref = np.array([[float(v) for v in line.split(",")] for line in out[1:]])
    np.testing.assert_array_equal(u_ref, u)


def test_su1995_exports_with_a_q_dot_argument_and_matches(tmp_path):
    sc = _scenario(
        "two_link_paper",
        controller={
            "name": "su1995",
            "gains": _paper_gains(velocity="measured", boundary_layer=25.0),
        },
    )
    header = _verified_header(sc, tmp_path / "c", "two_link_paper", duration=0.3, mode="step_ref")
    assert re.search(
        r"_step\(two_link_paper_state \*s, long long k, const double q\[\w+\], "
        r"const double I\[\w+\], const double q_dot\[\w+\], double u\[\w+\]\)",
        header,
    )
    assert "#define TWO_LINK_PAPER_MEASURES_Q_DOT 1" in header


def test_su1995_with_differenced_velocity_declares_no_q_dot(tmp_path):
    sc = _scenario(
        "two_link_paper",
        controller={"name": "su1995", "gains": _paper_gains(velocity="difference")},
    )
    art = export_controller(sc, tmp_path / "c", name="su_diff", timing=False)
    assert art.manifest["inputs"] == ["q", "I"]
    assert "q_dot" not in (tmp_path / "c" / "su_diff_controller.h").read_text().split("N_GAINS")[1]
    rep = verify(sc, artefact=art, duration=0.3)
    assert rep.status == "ok" and rep.rel_du <= 1e-6, rep.format()


# --------------------------------------------------------------------------- a user's law


class PositionOnlyPD(Law):
    """A law written here: voltage PD on q alone (declares only q), with its own state."""

    name = "test_export_pd"
    inputs = ("q",)

    def __init__(self, n, Ts, trajectory, R, Kp=30.0, Kd=3.0):
        super().__init__(n, Ts)
        self.trajectory = trajectory
        self.R = np.asarray(R, float)
        self.Kp, self.Kd = float(Kp), float(Kd)

    def initial_state(self):
        return {"q_tilde_prev": np.zeros(self.n), "samples": np.zeros(1)}

    def parameters(self):
        return {"Kp": np.array([self.Kp]), "Kd_Ts": np.array([self.Kd / self.Ts]), "R": self.R}

    def update(self, ops, x, y, r, p, first):
        q_tilde = y["q"] - r["q_d"]
        dq = ops.where(first, ops.zeros(self.n), q_tilde - x["q_tilde_prev"])
        I_d = -p["Kp"] * q_tilde - p["Kd_Ts"] * dq
        u = p["R"] * I_d
        return u, {"I_d": I_d}, {"q_tilde_prev": q_tilde, "samples": x["samples"] + 1.0}


@register_law("test_export_pd")
def _make_pd(gains, ctx):
    return PositionOnlyPD(ctx.robot.n, ctx.Ts, ctx.trajectory, ctx.actuators.R0, **gains)


def test_a_registered_law_exports_with_exactly_its_declared_inputs(tmp_path):
    sc = _scenario("two_link_paper", controller={"name": "test_export_pd", "gains": {}})
    header = _verified_header(sc, tmp_path / "c", "pd", duration=0.5)
    assert re.search(
        r"int pd_step\(pd_state \*s, long long k, const double q\[PD_N\], "
        r"double u\[PD_N\]\);",
        header,
    )
    assert "#define PD_N_ALPHA 0" in header and "#define PD_HAS_GAINS 0" in header
    ctl = Artefact.open(tmp_path / "c").load()
    ctl.init(np.zeros(2), None)
    assert ctl.alpha_hat().size == 0 and ctl.delta_hat().size == 0
    assert ctl.get_params()[:2].tolist() == [30.0, 3.0 / 1e-4]


# --------------------------------------------------------------------------- the build cache


def test_an_export_of_the_same_sources_reuses_the_build_and_make_sees_it_done(
    tmp_path, monkeypatch
):
    """The second export of the same law (another directory) copies the first's build from
    the cache instead of running make: the same bytes, newer than the sources (``make -q``
    finds nothing to do), a library that gives the same u; ``cache clear`` empties it.
    (An edited source is another key: test_verify_fails_on_a_wrong_c_law_and_says_where.)"""
    from rledctl.export import build
    from rledctl.export.csource import build_outputs

    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))
    commands = []
    run = build.run_process
    monkeypatch.setattr(
        build, "run_process", lambda cmd, **kw: commands.append(cmd) or run(cmd, **kw)
    )
    sc = _scenario("two_link_paper", controller={"name": "test_export_pd", "gains": {}})
    first = export_controller(sc, tmp_path / "a", name="pd", timing=False)
    assert any(Path(c[0]).name == "make" for c in commands)
    assert len(list((tmp_path / "cache" / "export").iterdir())) == 1
    commands.clear()
    second = export_controller(sc, tmp_path / "b", name="pd", timing=False)
    assert second.built and not any(Path(c[0]).name == "make" for c in commands), commands
    outputs = build_outputs("pd")
    for f in outputs:
        assert (second.out_dir / f).read_bytes() == (first.out_dir / f).read_bytes(), f
    make = shutil.which("make")
    up_to_date = subprocess.run([make, "-q", "-C", str(second.out_dir), *outputs[3:]])
    assert up_to_date.returncode == 0
    q, I = np.array([0.6, 0.15]), np.zeros(2)
    a, b = first.load(), second.load()
    np.testing.assert_array_equal(a.init(q, I), b.init(q, I))
    np.testing.assert_array_equal(a.step(1, q + 1e-3, I), b.step(1, q + 1e-3, I))
    assert build.clear_builds() == len(outputs)
    assert not (tmp_path / "cache" / "export").exists()  # emptied and removed


# --------------------------------------------------------------------------- C API


def test_init_and_step_semantics(paper):
    _, art = paper
    ctl = art.load()
    q0, I0 = np.array([0.6, 0.15]), np.zeros(2)
    u0 = ctl.init(q0, I0)
    assert ctl.sample == 0
    np.testing.assert_array_equal(ctl.step(0, q0, I0), u0)  # repeat sample 0: no advance
    u1 = ctl.step(1, q0 + 1e-3, I0)
    np.testing.assert_array_equal(ctl.step(1, q0 + 1e-3, I0), u1)
    assert ctl.sample == 1
    with pytest.raises(RledError, match="neither the current sample"):
        ctl.step(3, q0, I0)
    # run-time parameters: sigma = 0 freezes alpha_hat
    p = ctl.get_params()
    fields = {f["name"]: f for f in art.manifest["params"]}
    p[fields["sigma"]["offset"]] = 0.0
    ctl.set_params(p)
    a1 = ctl.alpha_hat()
    ctl.step(2, q0 + 2e-3, I0)
    np.testing.assert_array_equal(ctl.alpha_hat(), a1)


def test_c_init_returns_error_codes_on_null_or_mis_sized_buffers(paper):
    _, art = paper
    ctl = art.load()
    D = ctypes.POINTER(ctypes.c_double)
    q = (ctypes.c_double * 2)(0.5, 0.2)
    I = (ctypes.c_double * 2)(0.0, 0.0)
    u = (ctypes.c_double * 2)()
    size = ctl.state_size
    fresh = (ctypes.c_double * ctl.state_doubles)()
    ptr = ctypes.cast(fresh, ctypes.c_void_p)
    qp, Ip, up = (ctypes.cast(a, D) for a in (q, I, u))
    assert ctl.call("init", None, size, None, qp, Ip, up) == -1  # NULL state
    assert ctl.call("init", ptr, size - 8, None, qp, Ip, up) == -2  # mis-sized
    assert ctl.call("init", ptr, size + 8, None, qp, Ip, up) == -2
    assert ctl.call("init", ptr, size, None, None, Ip, up) == -1  # NULL q
    assert ctl.call("step", ptr, 1, qp, Ip, up) == -3  # not initialised
    assert ctl.call("init", ptr, size, None, qp, Ip, None) == 0  # u0 may be NULL
    assert ctl.call("step", ptr, 1, qp, Ip, up) == 0
    assert ctl.call("step", ptr, 1, qp, Ip, None) == -1
    assert ctl.call("step", ptr, 5, qp, Ip, up) == -4
    p = (ctypes.c_double * 50)()
    assert ctl.call("set_param_vector", ptr, ctypes.cast(p, D), 42) == -2
    assert ctl.call("get_param_vector", ptr, ctypes.cast(p, D), 44) == -2
    assert ctl.call("get_param_vector", ptr, ctypes.cast(p, D), 43) == 0
    assert ctl.strerror(-2).startswith("state buffer of the wrong size")


def test_a_parameter_vector_of_the_wrong_size_is_one_line(paper):
    _, art = paper
    ctl = art.load()
    ctl.init(np.array([0.6, 0.15]), np.zeros(2))
    with pytest.raises(ConfigError) as err:
        ctl.set_params(np.zeros(42))
    assert "42 parameter values given, the export has 43" in str(err.value)
    assert "\n" not in str(err.value)


def test_an_artefact_of_another_law_is_refused_in_one_line(paper):
    _, art = paper
    other = _scenario("two_link_paper", controller={"name": "test_export_pd", "gains": {}})
    with pytest.raises(ConfigError) as err:
        verify(other, artefact=art)
    msg = str(err.value)
    assert "re-export" in msg and "\n" not in msg and "test_export_pd" in msg


def test_gains_map_reproduces_the_laws_parameters(paper):
    """C ``params_from_gains`` at the defaults and with a changed sigma/gamma vs the Python law."""
    from rledctl.control import HybridGains
    from rledctl.control.hybrid import HybridAdaptiveRobust

    sc, art = paper
    ctl = art.load()
    m = art.manifest
    g = np.concatenate([np.asarray(f["default"], float) for f in m["gains"]])
    p = np.concatenate([np.asarray(f["default"], float) for f in m["params"]])
    D = ctypes.POINTER(ctypes.c_double)
    fn = ctl.lib.two_link_paper_params_from_gains
    fn.argtypes, fn.restype = [D, D], ctypes.c_int
    out = p.copy()
    assert fn(g.ctypes.data_as(D), out.ctypes.data_as(D)) == 0
    np.testing.assert_allclose(out, p, rtol=1e-14, atol=0)
    setup = sc.build()
    law = setup.controller
    at = {f["name"]: f["offset"] for f in m["gains"]}
    g2 = g.copy()
    g2[at["gamma"]] = 7.0
    g2[at["sigma"]] = 0.5
    out = p.copy()
    assert fn(g2.ctypes.data_as(D), out.ctypes.data_as(D)) == 0
    gains = replace(law.gains, gamma=7.0, sigma=0.5)
    assert isinstance(gains, HybridGains)
    other = HybridAdaptiveRobust(
        law.regressor, law.actuators, gains, law.trajectory, law.Ts, setup.robot
    )
    want = np.concatenate([np.atleast_1d(v) for v in other.parameters().values()])
    np.testing.assert_allclose(out, want, rtol=1e-14, atol=0)
    g2[at["gamma"]] = -1.0
    assert fn(g2.ctypes.data_as(D), out.ctypes.data_as(D)) == -6


# --------------------------------------------------------------------------- references


def test_point_to_point_reference_in_c_is_numpys(tmp_path):
    wp = [[0.5, 0.25], [0.9, -0.1], [0.2, 0.4]]
    traj = {"type": "point_to_point", "waypoints": wp, "durations": [0.1, 0.15], "t_start": 0.02}
    sc = _scenario(
        "two_link_practical", trajectory=traj, simulation={"duration": 0.3, "log_every": 1}
    )
    setup = sc.build()
    tl = trace_law(setup.controller, setup.trajectory, "p2p")
    t = np.concatenate([np.linspace(0, 0.3, 3001), [0.02, 0.12, 0.27]])
    got = tl.ref_fn.map(t.size)(t[None, :])
    for a, b in zip(got, setup.trajectory.evaluate(t), strict=True):
        np.testing.assert_array_equal(np.asarray(a).T, b)
    art = export_controller(sc, tmp_path / "c", name="p2p", timing=False)
    ctl = art.load()
    res = run_compiled(setup, progress=False)
    refs = setup.trajectory.evaluate(res.t)
    for k in range(len(res.t)):
        u = ctl.init(res.q[k], res.I[k]) if k == 0 else ctl.step(k, res.q[k], res.I[k])
        assert np.array_equal(u, res.u[k]), k
    del refs


def test_a_csv_spline_gets_only_the_step_ref_variant(tmp_path):
    csv = tmp_path / "traj.csv"
    t = np.linspace(0, 1, 11)
    csv.write_text("t,q1,q2\n" + "\n".join(f"{a},{0.5 + 0.1 * a},{0.25 - 0.1 * a}" for a in t))
    sc = _scenario("two_link_practical", trajectory={"type": "csv", "path": str(csv)})
    art = export_controller(sc, tmp_path / "c", name="spline", timing=False)
    assert not art.manifest["has_reference"]
    note = art.manifest["reference_note"]
    assert "SplineTrajectory" in note and "spline_step_ref" in note and "\n" not in note
    header = (tmp_path / "c" / "spline_controller.h").read_text()
    assert "int spline_step(" not in header and "int spline_step_ref(" in header
    rep = verify(sc, artefact=art, duration=0.2)
    assert rep.mode == "step_ref" and rep.status == "ok" and rep.rel_du <= 1e-12, rep.format()


# --------------------------------------------------------------------------- bad input


def test_a_plain_python_controller_cannot_be_exported(tmp_path):
    class Plain:
        name = "plain"
        needs_velocity = False

        def reset(self, t0, q0, I0):
            pass

        def step(self, t, q, I):
            return np.zeros(2)

        def log(self):
            return {}

    setup = replace(_scenario("two_link_paper").build(), controller=Plain())
    with pytest.raises(ConfigError) as err:
        export_controller(setup, tmp_path / "c")
    msg = str(err.value)
    assert "plain Python controller with no compiled form" in msg and "\n" not in msg
    assert not (tmp_path / "c").exists()


def test_cli_export_writes_sources_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "cli"
    assert (
        main(
            [
                "export",
                str(CONFIGS / "two_link_paper.yaml"),
                "--out",
                str(out),
                "--no-build",
                "--name",
                "paper_c",
                "--json",
            ]
        )
        == 0
    )
    names = {p.name for p in out.iterdir()}
    assert {
        "paper_c_controller.c",
        "paper_c_controller.h",
        "paper_c_law.c",
        "main.c",
        "Makefile",
        "README.md",
        "paper_c_controller.json",
    } <= names
    capsys.readouterr()
    assert (
        main(["export", str(CONFIGS / "two_link_paper.yaml"), "--out", str(out), "--no-build"]) == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith("rledctl: error: export:") and "--force" in err and "\n" not in err
    assert main(["export", "two_link", "--out", str(tmp_path / "x")]) == 2
    assert (
        main(
            [
                "export",
                str(CONFIGS / "two_link_paper.yaml"),
                "--name",
                "1bad",
                "--out",
                str(tmp_path / "y"),
                "--no-build",
            ]
        )
        == 2
    )
    assert "not a C identifier" in capsys.readouterr().err


def test_a_parameter_named_like_a_c_keyword_is_refused(paper):
    class Keyword(PositionOnlyPD):
        def parameters(self):
            return {**super().parameters(), "double": np.array([1.0])}

    setup = paper[0].build()
    law = Keyword(2, setup.settings.Ts, setup.trajectory, np.ones(2))
    with pytest.raises(ConfigError, match="'double' cannot be a C struct field"):
        trace_law(law, setup.trajectory, "kw")


def test_cli_export_verify_reports_the_agreement(tmp_path, capsys):
    out = tmp_path / "v"
    args = ["export", str(CONFIGS / "two_link_practical.yaml"), "--out", str(out), "--verify"]
    assert main([*args, "--verify-duration", "0.05", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["verify"]["ok"] and report["verify"]["rel_du"] <= 1e-12
    assert report["timing"]["ns_per_step"] > 0 and "ratio_to_pin_aba" in report["timing"]
    readme = (out / "README.md").read_text()
    assert "Verified by `rledctl export --verify`" in readme
    # the stack of one step, bounded at export (gcc -fstack-usage): the frames it can reach
    stack = json.loads((out / "two_link_practical_controller.json").read_text())["stack"]
    frames = stack["frames"]
    assert stack["function"] == "two_link_practical_step"
    assert {"two_link_practical_step", "two_link_practical_law"} <= set(frames)
    assert not any("gain" in f or f.endswith("_init") for f in frames), frames
    assert stack["bound_bytes"] == sum(frames.values()) > 0
    assert 0 < stack["largest_frame_bytes"] == max(frames.values())
    assert f"Stack: at most **{stack['bound_bytes']} bytes** per" in readme


_NAN_LAW = voltage_law(
    "nan_law",
    "NaNLaw",
    parameters='{"z": np.zeros(1)}',
    voltage='y["q"] * 0.0 + ops.sqrt(p["z"] - 1.0)',
    parameters_doc="z: zero",
)


def test_export_verify_of_a_law_that_returns_nan_is_one_line_and_leaves_nothing(tmp_path, capsys):
    """issue 31: `internal error: CalledProcessError` (the timing program's exit status), exit
    1, and 16 files left in --out. Now: one line naming the law and its file, exit 2, no
    --out."""
    (tmp_path / "nan_law.py").write_text(_NAN_LAW)
    ctl = tmp_path / "ctl.yaml"
    ctl.write_text("name: nan_law\nplugin: nan_law.py\ngains: {}\n")
    out = tmp_path / "o"
    args = ["export", "--controller", str(ctl), "--out", str(out), "--verify"]
    assert main([*args, "--verify-duration", "0.01"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rledctl: error: export: law 'nan_law' ("), err
    assert str(tmp_path / "nan_law.py") in err[0] and "u is not finite" in err[0], err
    assert not out.exists()


def test_sources_are_c99_without_heap_and_include_only_libm(paper):
    _, art = paper
    name = art.name
    for fname in (f"{name}_controller.c", f"{name}_law.c", f"{name}_controller.h"):
        text = (art.out_dir / fname).read_text()
        assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", text), fname
        includes = set(re.findall(r"#include\s+(\S+)", text))
        assert includes <= {
            "<math.h>",
            "<stddef.h>",
            f'"{name}_controller.h"',
            f'"{name}_law.h"',
        }, (fname, includes)
    mk = (art.out_dir / "Makefile").read_text()
    assert "-std=c99 -Wall -Wextra -Werror -O2" in mk
    if shutil.which("nm"):  # every external symbol carries the prefix: exports link together
        out = subprocess.run(
            ["nm", "-g", "--defined-only", str(art.static_library)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        symbols = [ln.split()[-1] for ln in out.splitlines() if len(ln.split()) == 3]
        assert symbols and all(sym.startswith(f"{name}_") for sym in symbols), symbols
    for fname in (f"{name}_controller.c", f"{name}_law.c"):  # -pedantic holds too
        flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-fsyntax-only"]
        subprocess.run(["gcc", *flags, str(art.out_dir / fname)], check=True)
    assert math.isfinite(art.manifest["Ts"])
