"""The compiled backend (symbolic/closed_loop.py) runs the python backend's loop: same log
times, same numbers to round-off, same divergence report; its library is cached by content
and rebuilt only when the structure changes; without a compiler it still runs (VM).

Agreement measured here (two_link, Ts = 1e-4 s, 2 RK4 substeps):

- paper case (sgn(Ĩ) relay), 1 s: max|q_compiled − q_python| = 2.0e-9 rad. The relay's loop
  amplifies round-off ~10× per 0.1 s: one ulp in q(0) of the *compiled* run alone grows the
  same way (5.6e-10 at 1 s, 3e-5 at 2 s), so over 20 s the two backends differ at the
  chattering scale (4.7e-4 rad) while their RMS tracking errors agree to 2e-6 relative.
- practical case (boundary layer sat(Ĩ/ε)), 20 s: 3.8e-15 rad (2 s are checked here).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rledctl import load_robot
from rledctl.control import HybridAdaptiveRobust, HybridGains
from rledctl.errors import ConfigError
from rledctl.model.actuators import ActuatorSet
from rledctl.model.trajectory import Sinusoid
from rledctl.sim.compiled import compile_loop, run_compiled
from rledctl.sim.loop import LoopSettings, Measurement
from rledctl.sim.plant import RLEDPlant
from rledctl.sim.run import simulate
from rledctl.sim.scenario import load_scenario
from rledctl.sim.system import Setup
from rledctl.symbolic import codegen
from rledctl.symbolic.regressor import derive_regressor

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _scenario(name: str = "two_link_paper", **sections):
    return load_scenario(CONFIGS / f"{name}.yaml").with_updates(**sections)


def _python(setup):
    return simulate(setup, backend="python")


def _both(scenario):
    """(compiled, python) results of a scenario, each from its own build."""
    return run_compiled(scenario.build()), _python(scenario.build())


def _max_diff(a, b, key: str = "q") -> float:
    x, y = getattr(a, key), getattr(b, key)
    assert x.shape == y.shape, f"{key}: shapes {x.shape} vs {y.shape}"
    return float(np.max(np.abs(x - y), initial=0.0))


def _arm_setup(robot_name: str, duration: float, **gains) -> Setup:
    """A hybrid scenario built by hand: 10 N·m/A motors (J = 0.5 kg·m²), sinusoids about
    the reference posture, q(0) 0.02 rad off."""
    robot = load_robot(robot_name)
    joints = {j: {"L": 1e-3, "R": 1.0, "KN": 10.0, "J": 0.5} for j in robot.joint_names}
    for j in joints.values():
        j["nominal"] = {"L": 0.9e-3, "R": 1.1, "Ke": 9.5}
    actuators = ActuatorSet.from_dict({"joints": joints}, robot)
    regressor = _regressor(robot_name)
    trajectory = Sinusoid(robot.q_reference, 0.2, 0.3)
    Ts = 1e-4
    controller = HybridAdaptiveRobust(
        regressor, actuators, HybridGains(**gains), trajectory, Ts, robot
    )
    q_d0, qd_dot0, _, _ = trajectory.evaluate(0.0)
    settings = LoopSettings(
        Ts=Ts, duration=duration, substeps=2, log_every=10, max_current=1e4, max_velocity=100
    )
    plant = RLEDPlant(robot, actuators)
    return Setup.from_plant(plant, controller, trajectory, q_d0 + 0.02, qd_dot0, settings=settings)


_REGRESSORS: dict[str, object] = {}


def _regressor(name: str):
    if name not in _REGRESSORS:
        _REGRESSORS[name] = derive_regressor(load_robot(name))
    return _REGRESSORS[name]


_BL = {"kappa": 5.0, "gamma": math.sqrt(30.0), "Gamma": 0.5, "sigma": 50.0, "boundary_layer": 2.0}


# --------------------------------------------------------------------------- agreement


def test_paper_case_agrees_with_the_python_backend_for_1_s():
    compiled, python = _both(_scenario(simulation={"duration": 1.0}))
    np.testing.assert_array_equal(compiled.t, python.t)
    dq = _max_diff(compiled, python)
    assert dq < 1e-8, f"paper case, 1 s: max|Δq| = {dq:.3e} rad (measured 2.0e-9)"
    d_alpha = _max_diff(compiled, python, "alpha_hat")
    assert d_alpha < 1e-7, f"max|Δα̂| = {d_alpha:.3e}"
    assert compiled.info["backend"] == "compiled" and compiled.info["status"] == "ok"
    _check_total_variation(compiled, python, rtol=1e-7)  # measured 6.5e-9 (relay growth)


def _check_total_variation(compiled, python, rtol: float = 1e-9) -> None:
    """Σ_k |u_k − u_{k−1}| over every sample, when the python backend counts it too."""
    tv_p = python.info.get("u_total_variation")
    if tv_p is not None:
        np.testing.assert_allclose(compiled.info["u_total_variation"], tv_p, rtol=rtol)


@pytest.mark.slow  # 2 s on the python backend; the paper case (1 s) and ur5 agree in make test
def test_boundary_layer_case_agrees_to_round_off():
    compiled, python = _both(_scenario("two_link_practical", simulation={"duration": 2.0}))
    dq, dI = _max_diff(compiled, python), _max_diff(compiled, python, "I")
    assert dq < 1e-12, f"practical case, 2 s: max|Δq| = {dq:.3e} rad (measured 3.4e-15)"
    assert dI < 1e-9, f"practical case, 2 s: max|ΔI| = {dI:.3e} A"


def test_relay_amplifies_one_ulp_of_q0_but_a_boundary_layer_does_not():
    """The paper case's backend difference is the loop's own sensitivity, not an error:
    perturbing q(0) by one ulp in the compiled backend alone grows as fast."""
    growth = {}
    for name in ("two_link_paper", "two_link_practical"):
        setup = _scenario(name, simulation={"duration": 1.0}).build()
        a = run_compiled(setup)
        b = run_compiled(replace(setup, q0=np.nextafter(setup.q0, np.inf)))
        growth[name] = _max_diff(a, b)
    assert 1e-12 < growth["two_link_paper"] < 1e-7, growth
    assert growth["two_link_practical"] < 1e-13, growth


def test_ur5_hybrid_agrees_with_the_python_backend():
    setup = _arm_setup("ur5", 0.2, **_BL)
    compiled = run_compiled(setup)
    python = _python(_arm_setup("ur5", 0.2, **_BL))
    np.testing.assert_array_equal(compiled.t, python.t)
    dq, da = _max_diff(compiled, python), _max_diff(compiled, python, "alpha_hat")
    assert dq < 1e-12, f"ur5, 0.2 s: max|Δq| = {dq:.3e} rad (measured 2.5e-16)"
    assert da < 1e-9, f"ur5, 0.2 s: max|Δα̂| = {da:.3e}"


@pytest.mark.parametrize(
    ("controller", "gains", "tol"),
    [
        ("hybrid_fixed", {}, 1e-12),
        ("su1995", {"velocity": "measured"}, 1e-10),
        ("su1995", {"velocity": "difference"}, 1e-10),
        ("computed_torque", None, 1e-12),
    ],
)
def test_baselines_agree_with_the_python_backend(controller, gains, tol):
    base = _scenario().spec.controller.gains
    g = {} if gains is None else {**base, **gains}
    scenario = _scenario(controller={"name": controller, "gains": g}, simulation={"duration": 0.1})
    compiled, python = _both(scenario)
    assert compiled.info["controller"] == python.info["controller"] == controller
    for key in ("q", "I", "u", "I_des", "alpha_hat", "delta_hat"):
        scale = max(1.0, float(np.max(np.abs(getattr(python, key)), initial=0.0)))
        d = _max_diff(compiled, python, key) / scale
        assert d < tol, f"{controller} {gains}: max|Δ{key}|/max(1, |{key}|) = {d:.3e}"
    _check_total_variation(compiled, python)


def test_encoder_and_current_noise_match_the_python_backend():
    scenario = _scenario(
        "two_link_practical",
        measurement={"encoder_counts": 4096, "current_noise_std": 0.3, "seed": 7},
        simulation={"duration": 0.1},
    )
    compiled, python = _both(scenario)
    dq, du = _max_diff(compiled, python), _max_diff(compiled, python, "u")
    assert dq < 1e-12 and du < 1e-8, f"encoder + noise: max|Δq| = {dq:.3e}, max|Δu| = {du:.3e}"


def test_log_times_with_an_unaligned_last_sample_match_the_python_backend():
    scenario = _scenario(simulation={"duration": 0.0123, "log_every": 7})
    compiled, python = _both(scenario)
    np.testing.assert_array_equal(compiled.t, python.t)
    assert compiled.t[-1] == pytest.approx(0.0123)
    assert _max_diff(compiled, python) < 1e-14
    assert _max_diff(compiled, python, "u") < 1e-9


def test_divergence_is_reported_with_its_time_cause_and_partial_log():
    # the paper's gains draw ~500 A at t = 0: a 300 A limit stops the run after sample 3,
    # inside the first logged block of 7 samples (replayed sample by sample)
    scenario = _scenario(simulation={"duration": 0.5, "max_current": 300.0, "log_every": 7})
    compiled, python = _both(scenario)
    assert compiled.info["status"] == python.info["status"] == "diverged"
    dc, dp = compiled.info["divergence"], python.info["divergence"]
    assert dc["t"] == pytest.approx(dp["t"], abs=1e-12), (dc, dp)
    assert dc["cause"] == dp["cause"], (dc, dp)
    assert dc["t"] == pytest.approx(4e-4) and compiled.t[-1] == pytest.approx(4e-4)
    np.testing.assert_array_equal(compiled.t, python.t)
    assert _max_diff(compiled, python, "I") < 1e-9
    assert _max_diff(compiled, python, "u") < 1e-9
    _check_total_variation(compiled, python)


def test_simulate_runs_the_compiled_backend_by_default():
    res = simulate(_scenario(simulation={"duration": 0.01}), progress=False)
    assert res.info["backend"] == "compiled" and res.info["scenario"] == "two_link_paper"
    with pytest.raises(ConfigError, match="unknown backend 'gpu'"):
        simulate(_scenario(), backend="gpu")


def test_a_plain_python_controller_is_a_config_error_on_the_compiled_backend():
    class Plain:  # the Controller protocol, not a Law: python backend only
        name, needs_velocity, n, Ts = "plain", False, 2, 1e-4

        def reset(self, t0, q0, I0):
            pass

        def step(self, t, q, I):
            return np.zeros(2)

        def log(self):
            return {"I_des": np.zeros(2), "alpha_hat": np.zeros(0), "delta_hat": np.zeros(0)}

    setup = _scenario(simulation={"duration": 0.01}).build()
    setup.controller = Plain()
    with pytest.raises(ConfigError, match="controller 'plain' is a plain Python.*backend='python'"):
        run_compiled(setup)
    assert simulate(setup, backend="python").info["status"] == "ok"  # the python backend runs it


def test_a_subclass_of_a_law_compiles_and_agrees():
    class Custom(HybridAdaptiveRobust):
        name = "custom"

    setup = _scenario(simulation={"duration": 0.05}).build()
    c = setup.controller
    setup.controller = Custom(c.regressor, c.actuators, c.gains, c.trajectory, c.Ts)
    a, b = run_compiled(setup), simulate(setup, backend="python")
    assert a.info["controller"] == "custom" and a.info["compiled_code"]
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- the cache


def _libraries(root: Path) -> dict[str, int]:
    """Each library's inode: a rebuild replaces the file (a new inode), a reuse only touches
    it (its mtime is the cache's least-recently-used order)."""
    return {p.name: p.stat().st_ino for p in root.glob("*.so")}


def test_the_library_step_reads_unguarded_inputs_and_a_null_input_as_zeros():
    """The loop's C reads its inputs without CasADi's null test at every element (issue 32:
    ~1000 branches a ur5 sample); the exported step still reads a null input as zeros, as
    CasADi's convention and VM have it: its numbers with r = NULL are the VM's with r = 0,
    and with every input given the VM's, bit for bit."""
    import ctypes
    import re

    from rledctl.sim.compiled import loop_source

    setup = _arm_setup("ur5", 0.01, **_BL)  # ur5: the ABA is a function of its own in the C
    runner = compile_loop(setup)
    assert runner.compiled
    step = runner.loop.step
    source = loop_source(step, runner.loop.log_every)
    guarded = re.findall(r"arg\[\d+\]\? arg\[\d+\]\[\d+\]", source)
    assert not guarded, f"inputs still read through their null test: {guarded[:3]}"
    lib = ctypes.CDLL(str(runner.library))
    fn = lib[step.name()]
    fn.restype = ctypes.c_int
    X = runner.loop.initial_state(setup.q0, setup.q_dot0, setup.I0)
    X[: setup.robot.n] += 0.1  # off the reference: every term of the step nonzero
    r = np.concatenate([[0.0], *setup.trajectory.evaluate(0.0), np.zeros(setup.robot.n)])
    p = np.ascontiguousarray(runner.loop.p_value)
    for given in (r, None):
        X_next, y = np.zeros(step.nnz_out(0)), np.zeros(step.nnz_out(1))
        arg = (ctypes.c_void_p * step.sz_arg())(
            X.ctypes.data, None if given is None else given.ctypes.data, p.ctypes.data
        )
        res = (ctypes.c_void_p * step.sz_res())(X_next.ctypes.data, y.ctypes.data)
        iw = (ctypes.c_longlong * max(step.sz_iw(), 1))()
        w = np.zeros(max(step.sz_w(), 1))
        assert fn(arg, res, iw, ctypes.c_void_p(w.ctypes.data), 0) == 0
        vm = step(X, np.zeros_like(r) if given is None else r, p)
        for ours, theirs in zip((X_next, y), vm, strict=True):
            theirs = np.asarray(theirs).ravel()
            assert ours.tobytes() == theirs.tobytes(), np.max(np.abs(ours - theirs))


def test_an_if_else_is_one_select_in_the_loops_c_and_the_same_doubles_as_the_vm():
    """CasADi writes an SX if_else(c, x, y) as (c ? x : 0) + (!c ? y : 0): four statements;
    the loop's C writes one select and adds +0. (issue 32: 412 a panda sample; 0.93 of the
    panda chunk's time). The doubles stay CasADi's: a −0 selected becomes +0 in both forms,
    a NaN stays NaN, a NaN condition selects x — checked bit for bit against the VM on
    inputs that hit each case, through the library's exported step."""
    import ctypes

    import casadi as ca

    from rledctl.sim.compiled import LOOP_FLAGS, loop_source

    X, r, p = ca.SX.sym("X", 4), ca.SX.sym("r", 4), ca.SX.sym("p", 2)
    low = ca.if_else(X < p[0], p[0], X)  # a clip, as Π's projection writes it
    clip = ca.if_else(low > p[1], p[1], low)
    picked = ca.if_else(r, X * 2.0, X)  # a non-boolean condition: NaN and ±0 among them
    step = ca.Function("rledctl_test_select", [X, r, p], [clip + r, ca.vertcat(picked, low)])
    source = loop_source(step, 1)
    assert source.count("+0.);") == 12, source.count("+0.);")  # 3 if_else on 4 elements
    assert "=(!a" not in source
    lib = codegen.build_library(step.name(), source, LOOP_FLAGS, None)
    if lib is None:
        pytest.skip("no C compiler")
    fn = ctypes.CDLL(str(lib))[step.name()]
    fn.restype = ctypes.c_int
    nan, inf = math.nan, math.inf
    cases = [
        ([-0.0, 0.0, 5.0, -5.0], [0.0, -0.0, nan, 1.0], [-1.0, 1.0]),
        ([nan, -0.0, 0.5, inf], [1.0, 2.0, -0.0, -inf], [-0.0, 0.0]),
        ([-2.0, 2.0, -0.0, nan], [nan, 0.0, 3.0, -0.0], [0.0, 0.0]),
        ([0.25, -0.75, -inf, 1e300], [-1e-300, 5e-324, 0.0, 1.0], [-0.5, 0.5]),
    ]
    for values in cases:
        Xv, rv, pv = (np.array(v, float) for v in values)
        out0, out1 = np.zeros(4), np.zeros(8)
        arg = (ctypes.c_void_p * step.sz_arg())(Xv.ctypes.data, rv.ctypes.data, pv.ctypes.data)
        res = (ctypes.c_void_p * step.sz_res())(out0.ctypes.data, out1.ctypes.data)
        iw = (ctypes.c_longlong * max(step.sz_iw(), 1))()
        w = np.zeros(max(step.sz_w(), 1))
        assert fn(arg, res, iw, ctypes.c_void_p(w.ctypes.data), 0) == 0
        for ours, theirs in zip((out0, out1), step(Xv, rv, pv), strict=True):
            theirs = np.asarray(theirs, float).ravel()
            assert ours.tobytes() == theirs.tobytes(), (values, ours, theirs)


def test_the_step_computes_each_sin_and_cos_once_a_stage_and_shares_the_laws():
    """ur5 (its ABA a function of its own, called at the 4 stages of each plant step): sin θ
    and cos θ of the 5 joints whose rotation the ABA reads are computed by the step, 5 a
    stage, and passed in; the law's Φa at the measured q (no encoder: q itself) uses the
    first stage's instead of its own (issue 32: with one substep, 28 libm calls a sample
    before, 20 now)."""
    import casadi as ca

    from rledctl.sim.compiled import build_closed_loop

    loop = build_closed_loop(_arm_setup("ur5", 0.01, **_BL))
    step, stages = loop.step, 4 * loop.substeps
    aba = step.find_function("rledctl_cl_aba")

    def count(fn, op):
        return sum(fn.instruction_id(k) == op for k in range(fn.n_instructions()))

    assert count(step, ca.OP_CALL) == stages
    assert (count(aba, ca.OP_SIN), count(aba, ca.OP_COS)) == (0, 0)
    assert (count(step, ca.OP_SIN), count(step, ca.OP_COS)) == (5 * stages, 5 * stages)


def test_library_is_reused_and_rebuilt_only_when_the_structure_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path))
    first = compile_loop(_scenario(simulation={"duration": 0.01}).build())
    assert first.compiled
    libs = _libraries(tmp_path)
    assert len(libs) == 1, libs
    again = compile_loop(_scenario(simulation={"duration": 0.01}).build())
    assert _libraries(tmp_path) == libs, "the cached library was rebuilt"
    assert again.build_time_s < first.build_time_s
    # other gain values (and hybrid_fixed: σ = η = 0) are numbers in p: the same library
    gains = {**_scenario().spec.controller.gains, "sigma": 3.0, "Gamma": 10.0, "kappa": 4.0}
    compile_loop(_scenario(controller={"name": "hybrid", "gains": gains}).build())
    compile_loop(_scenario(controller={"name": "hybrid_fixed"}).build())
    assert _libraries(tmp_path) == libs, "a gain value changed the library"
    # a boundary layer (sat instead of sgn) and another robot change the code
    compile_loop(_scenario("two_link_practical").build())
    assert len(_libraries(tmp_path)) == 2
    compile_loop(_arm_setup("double_pendulum", 0.01, **_BL))
    assert len(_libraries(tmp_path)) == 3


def test_without_a_compiler_the_run_completes_in_the_vm_with_one_warning(tmp_path, monkeypatch):
    scenario = _scenario(simulation={"duration": 0.02})
    reference = run_compiled(scenario.build())  # generated C (cached)
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(codegen.shutil, "which", lambda _name: None)
    monkeypatch.setattr(codegen, "_warned", set())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vm = run_compiled(scenario.build())
        run_compiled(scenario.build())
    ours = [w for w in caught if "no C compiler" in str(w.message)]
    assert len(ours) == 1, [str(w.message) for w in caught]
    assert vm.info["compiled_code"] is False and vm.info["status"] == "ok"
    assert not list(tmp_path.glob("*.so"))
    assert _max_diff(vm, reference) == 0.0, "the VM and the generated C differ"


def test_cli_without_a_compiler_says_so_once_and_labels_the_vm(tmp_path, monkeypatch, capsys):
    """issue 31: ``rledctl: warning: rledctl: no C compiler on PATH`` (the prefix twice), and
    the result line said "compiled backend" although CasADi's VM ran the loop."""
    from rledctl.cli.main import main

    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(codegen.shutil, "which", lambda _name, **_kw: None)
    monkeypatch.setattr(codegen, "_warned", set())
    args = ["simulate", "--duration", "0.01", "--no-check", "--no-figures"]
    assert main([*args, "--out", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    compiler = [line for line in captured.err.splitlines() if "compiler" in line]
    assert compiler == ["rledctl: warning: no C compiler on PATH: running CasADi's VM (slower)"], (
        captured.err
    )
    head = captured.out.splitlines()[0]
    assert "compiled backend (CasADi's VM: no compiled code)" in head, head
    assert "to build the loop" in head and "compiled loop" not in head, head


def test_parametric_plant_shares_one_library_across_plants_and_agrees(tmp_path, monkeypatch):
    """With the plant's inertias as inputs, a heavier payload or scaled inertias reuse the same
    compiled library and give the same run as the constant form (which builds one per plant)."""
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario

    base = load_scenario(canonical_scenario_path()).with_updates(simulation={"duration": 0.05})
    variants = [
        base,
        base.with_updates(plant={"payload": {"mass": 0.35, "frame": "tool"}}),
        base.with_updates(plant={"inertia_scale": [1.2, 0.8]}),
    ]
    runs = {}
    for parametric in (True, False):
        cache = tmp_path / f"cache_{parametric}"
        monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(cache))
        runs[parametric] = [
            simulate(sc, progress=False, parametric_plant=parametric) for sc in variants
        ]
        loops = sorted(p.name for p in cache.glob("*.so") if "_cl_" in p.name or "chunk" in p.name)
        assert len(loops) == (1 if parametric else 3), loops
    for a, b in zip(runs[True], runs[False], strict=True):
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    assert not np.allclose(runs[True][0].q, runs[True][1].q), "the payload must change the run"


def test_a_sweep_over_three_payloads_builds_one_library_by_default(tmp_path, monkeypatch):
    """issue 32: plant numbers are inputs of the generated code by default, so payloads of
    0.2/0.3/0.4 kg (off the tool's axis: first moments the bare arm does not have) build one
    library, counted by the cache's own accounting; each run is its own plant's (the payload
    reaches the code) and agrees with the numbers compiled in."""
    from rledctl.cache import usage
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario

    base = load_scenario(canonical_scenario_path()).with_updates(simulation={"duration": 0.05})
    payloads = [
        base.with_updates(
            plant={"payload": {"mass": m, "frame": "tool", "offset": [0.0, 0.03, 0.02]}}
        )
        for m in (0.2, 0.3, 0.4)
    ]
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "sweep"))
    runs = [simulate(sc, progress=False) for sc in payloads]
    assert usage()["compiled"]["entries"] == 1, usage()["compiled"]
    assert all(r.info["compiled_code"] for r in runs)
    q_end = np.array([r.q[-1] for r in runs])
    assert np.min(np.abs(np.diff(q_end, axis=0))) > 1e-9, f"payloads gave the same run: {q_end}"
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "constant"))
    constant = simulate(payloads[2], progress=False, parametric_plant=False)
    assert usage()["compiled"]["entries"] == 1
    np.testing.assert_allclose(runs[2].q, constant.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs[2].I, constant.I, rtol=0, atol=1e-9)


def test_the_parametric_plant_keeps_the_structural_zeros_of_the_inertias():
    """The parametric ABA takes only the inertial parameters that are nonzero in the plant or
    the nominal arm (ur5's diagonal inertias: 26 of 60), so its code is the constant form's
    (within 1 % of its instructions, not +39 % with all 60 as inputs), and a plant with a
    nonzero where the loop has a zero cannot join its ensemble."""
    import pinocchio as pin

    from rledctl.sim.compiled import build_closed_loop, inertia_pattern
    from rledctl.sim.ensemble import EnsembleMismatch, member_inputs
    from rledctl.sim.plant import Payload, PlantDeviations
    from rledctl.symbolic.dynamics import aba_function, snapped_model

    setup = _arm_setup("ur5", 0.01, **_BL)
    pattern = inertia_pattern(setup.plant)
    assert pattern.shape == (60,) and int(pattern.sum()) == 26, pattern.sum()
    model = snapped_model(setup.plant.model)
    sizes = {
        "constant": aba_function(model).n_instructions(),
        "pattern": aba_function(model, parametric=True, pattern=pattern).n_instructions(),
        "all": aba_function(model, parametric=True).n_instructions(),
    }
    assert sizes["pattern"] <= 1.01 * sizes["constant"] < sizes["all"] / 1.3, sizes
    loop = build_closed_loop(setup)
    assert (
        loop.params.slices["plant.inertias"].stop - loop.params.slices["plant.inertias"].start == 26
    )
    X0, p = member_inputs(loop, setup)
    np.testing.assert_array_equal(p, loop.p_value)
    # q̈ of the loop's ABA on the plant's own numbers: Pinocchio's (the oracle)
    aba = aba_function(model, parametric=True, pattern=pattern)
    inertias, armature = setup.plant.inertial_parameters()
    rng = np.random.default_rng(3)
    data = setup.plant.model.createData()
    for _ in range(5):
        q, v, tau = rng.uniform(-2, 2, 6), rng.normal(size=6), rng.normal(size=6) * 5
        ours = np.asarray(aba(q, v, tau, inertias[pattern], armature)).ravel()
        ref = pin.aba(setup.plant.model, data, setup.robot.to_pin_q(q), v, tau)
        np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-10)
    held = PlantDeviations(
        payloads=(Payload(0.5, setup.robot.model.frames[-1].name, (0.01, 0.02, 0.03)),)
    )
    other = replace(setup, plant=RLEDPlant(setup.robot, setup.actuators, held))
    assert np.any(inertia_pattern(other.plant) & ~pattern)
    with pytest.raises(EnsembleMismatch, match="nonzero where"):
        member_inputs(loop, other)


# --------------------------------------------------------------------------- every law, every joint


SKEW = Path(__file__).resolve().parent / "data" / "skew_prismatic.urdf"
PLUGIN = Path(__file__).resolve().parent / "custom_laws.py"


def _skew_setup(law: str, gains: dict) -> Setup:
    """skew_prismatic (revolute about a skewed axis, prismatic, continuous, revolute) with
    viscous + Coulomb friction the laws do not model, encoders on every joint (prismatic:
    10 µm) and 0.05 A current noise: every part of the loop both backends must agree on."""
    from rledctl.control import LawContext, build_law, load_plugin
    from rledctl.sim.plant import PlantDeviations

    load_plugin(str(PLUGIN))
    setup = _arm_setup(str(SKEW), 0.3, **_BL)
    friction = PlantDeviations(viscous_friction=0.05, coulomb_friction=0.02)
    plant = RLEDPlant(setup.robot, setup.actuators, friction)
    ctx = LawContext(setup.robot, setup.regressor, setup.actuators, setup.trajectory, 1e-4, plant)
    measurement = Measurement(encoder_counts=2**16, linear_resolution=1e-5, current_noise_std=0.05)
    return replace(
        setup, plant=plant, controller=build_law(law, gains, ctx), measurement=measurement
    )


@pytest.mark.parametrize(
    ("law", "gains"),
    [
        ("hybrid", {**_BL, "w_bar0": "zero"}),
        ("hybrid_fixed", _BL),
        ("su1995", {**_BL, "velocity": "measured"}),
        ("computed_torque", {"saturate_voltage": False}),
        ("pd_current", {"Kp": 100.0, "Kd": 20.0}),
    ],
)
def test_every_law_agrees_with_friction_encoders_continuous_and_prismatic_joints(law, gains):
    compiled, python = run_compiled(_skew_setup(law, gains)), _python(_skew_setup(law, gains))
    assert compiled.info["status"] == python.info["status"] == "ok", compiled.info["divergence"]
    assert compiled.info["compiled_code"] and compiled.info["controller"] == law
    for key in ("q", "I", "u", "I_des", "alpha_hat", "delta_hat"):
        scale = max(1.0, float(np.max(np.abs(getattr(python, key)), initial=0.0)))
        d = _max_diff(compiled, python, key) / scale
        assert d < 1e-11, f"{law}: max|Δ{key}|/max(1, |{key}|) = {d:.3e} (measured ≤ 2e-14)"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("law", "gains"),
    [
        ("hybrid", None),
        ("hybrid_fixed", None),
        ("su1995", {"velocity": "measured"}),
        ("computed_torque", {"saturate_voltage": True}),
        ("pd_current", {"Kp": 400.0, "Kd": 40.0}),
    ],
)
def test_every_law_agrees_to_round_off_over_20_s_with_a_boundary_layer(law, gains):
    """The practical case (48 V, boundary layer ε = 2 A) at its full 20 s on both backends."""
    from rledctl.control import load_plugin

    load_plugin(str(PLUGIN))
    base = _scenario("two_link_practical").spec.controller.gains
    g = base if gains is None else ({**base, **gains} if law == "su1995" else gains)
    scenario = _scenario(
        "two_link_practical", controller={"name": law, "gains": g}, simulation={"duration": 20.0}
    )
    compiled, python = _both(scenario)
    assert compiled.info["status"] == python.info["status"] == "ok"
    dq = _max_diff(compiled, python)
    assert dq < 1e-12, f"{law}, 20 s: max|Δq| = {dq:.3e} rad"


def _reference_oracle(traj, t, noise):
    """r rows (t, q_d, q̇_d, q̈_d, q_d⁽³⁾, ν) from evaluate, stacked in NumPy."""
    return np.column_stack([t, *traj.evaluate(t), noise])


def test_fill_reference_of_a_sinusoid_runs_in_c_and_gives_evaluates_bits():
    from rledctl.sim.compiled import fill_reference, sinusoid_filler, sinusoid_rows

    assert sinusoid_filler() is not None, "the compiled sinusoid kernel failed its probe"
    rng = np.random.default_rng(3)
    n = 7
    traj = Sinusoid(
        rng.normal(size=n), rng.normal(size=n), rng.uniform(0, 5, n), rng.normal(size=n)
    )
    t = np.arange(41230, 45230) * 1e-4
    noise = rng.normal(size=(t.size, n))
    for nu in (noise, None):
        want = _reference_oracle(traj, t, np.zeros((t.size, n)) if nu is None else nu)
        R = np.full((t.size, 5 * n + 1), np.nan)
        assert sinusoid_rows(R, t, traj, nu), "the C path refused a chunk's layout"
        assert R.tobytes() == want.tobytes(), f"C rows differ: max {np.max(np.abs(R - want))}"
        R2 = np.full_like(R, np.nan)
        fill_reference(R2, t, traj, n, nu)
        assert R2.tobytes() == want.tobytes()
    # a layout the kernel does not write (a strided R) falls back to NumPy, the same bits
    wide = np.full((t.size, 2 * (5 * n + 1)), np.nan)
    R3 = wide[:, ::2]
    assert not sinusoid_rows(R3, t, traj, noise)
    fill_reference(R3, t, traj, n, noise)
    assert np.ascontiguousarray(R3).tobytes() == _reference_oracle(traj, t, noise).tobytes()


def test_sinusoid_kernel_that_rounds_differently_is_refused_by_its_probe(tmp_path, monkeypatch):
    # the probe is what makes the C path safe on another libm: a kernel whose q_d product is
    # rounded once more (to float) must be refused, and fill_reference then runs NumPy
    from rledctl.sim import compiled

    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path))  # the wrong kernel stays here

    source = compiled._SINUSOID_SOURCE.replace(
        "r[1 + i] = offset[i] + a[i] * s;", "r[1 + i] = offset[i] + (float)(a[i] * s);"
    )
    assert source != compiled._SINUSOID_SOURCE
    monkeypatch.setattr(compiled, "_SINUSOID_SOURCE", source)
    compiled._SINUSOID_FILLER.clear()
    try:
        assert compiled.sinusoid_filler() is None
        traj = Sinusoid([0.1, 0.2], [0.5, 0.3], [1.0, 2.0])
        t = np.arange(100) * 1e-3
        R = np.zeros((t.size, 11))
        assert not compiled.sinusoid_rows(R, t, traj)
        compiled.fill_reference(R, t, traj, 2)
        assert R.tobytes() == _reference_oracle(traj, t, np.zeros((t.size, 2))).tobytes()
    finally:
        compiled._SINUSOID_FILLER.clear()


def test_a_runs_logged_times_and_q_des_are_k_ts_and_evaluate_bit_for_bit():
    # the log's t and q_d come from the chunks' r rows (and the samples run one at a time):
    # exactly k·Ts and trajectory.evaluate(t)[0], with current noise drawn meanwhile
    scenario = _scenario(
        measurement={"current_noise_std": 0.1, "seed": 5},
        simulation={"duration": 0.8123, "log_every": 7},
    )
    setup = scenario.build()
    res = run_compiled(setup)
    Ts, le = setup.settings.Ts, setup.settings.log_every
    steps = int(round(setup.settings.duration / Ts))
    k = np.append(np.arange(0, steps, le), steps)
    assert res.t.tobytes() == (k * Ts).tobytes()
    assert res.q_des.tobytes() == setup.trajectory.evaluate(res.t)[0].tobytes()
