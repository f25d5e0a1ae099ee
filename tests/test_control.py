"""Controllers: every equation of the redesign (6)–(20) against values computed by hand, the
projection's properties, output feedback, and the baselines (su1995, computed torque).

No closed-loop simulation here: the controllers are fed chosen samples (t_k, q_k, I_k).
"""

from __future__ import annotations

import copy
import functools
import inspect
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import regressor_by_name, robot_by_name
from reference.by_hand import by_hand
from scipy.integrate import solve_ivp

from rledctl.control import (
    ComputedTorque,
    Controller,
    HybridAdaptiveRobust,
    HybridGains,
    LawContext,
    LawStepper,
    Su1995,
    available_laws,
    box_project,
    build_law,
    hybrid_fixed,
    project,
    projection_set,
    theorem_conditions,
)
from rledctl.errors import ConfigError
from rledctl.model.actuators import load_actuators
from rledctl.model.trajectory import Sinusoid

ACTUATORS = Path(__file__).resolve().parents[1] / "configs" / "example_actuators.yaml"
TS = 1e-3
T0 = 0.2
RTOL = 1e-12
#: Moderate gains (not the paper's) so that every term of u is of comparable size.
GAINS = HybridGains(
    kappa=2.0,
    gamma=3.0,
    Gamma=[0.5, 0.8],
    sigma=0.7,
    eta=(0.1, 0.2, 0.3),
    delta_hat0=(1e-4, 0.2, 0.3),
)
TRAJ = Sinusoid(offset=[0.1, -0.2], amplitude=[0.3, 0.2], frequency=[0.5, 0.8], phase=[0.0, 1.0])


@functools.cache
def _arm():
    robot = robot_by_name("two_link")
    return robot, regressor_by_name("two_link"), load_actuators(ACTUATORS, robot)


def _hybrid(gains: HybridGains = GAINS, Ts: float = TS, **kw) -> HybridAdaptiveRobust:
    _, reg, act = _arm()
    return HybridAdaptiveRobust(reg, act, gains, TRAJ, Ts, **kw)


def _samples(offsets=((0.02, -0.01), (0.021, -0.012), (0.019, -0.0135))):
    """Three samples (t_k, q_k, I_k): q_k = q_d(t_k) + chosen error, chosen currents."""
    currents = ((-11.5, -3.0), (-12.3, -2.5), (-11.3, -2.3))
    out = []
    for k, (e, I) in enumerate(zip(offsets, currents, strict=True)):
        t = T0 + k * TS
        out.append((t, TRAJ.evaluate(t)[0] + np.array(e), np.array(I)))
    return out


def _by_hand(ctrl, samples, w_bar0="zero_w"):
    _, reg, act = _arm()
    return by_hand(ctrl, samples, reg, act, TRAJ, TS, w_bar0)


def _run(ctrl, samples):
    """reset on sample 0, step(t0) again (no advance), then step on the others; states."""
    ctrl = LawStepper(ctrl)
    t0, q0, I0 = samples[0]
    ctrl.reset(t0, q0, I0)
    us = [ctrl.step(t0, q0, I0).copy()]
    states = [copy.deepcopy(ctrl.state)]
    for t, q, I in samples[1:]:
        us.append(ctrl.step(t, q, I).copy())
        states.append(copy.deepcopy(ctrl.state))
    return us, states


def _assert_close(actual, expected, what, rtol=RTOL, atol=0.0):
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=atol, err_msg=what)


# ------------------------------------------------------------------ the equations


@pytest.mark.parametrize("w_bar0", ["zero_w", "zero"])
def test_two_steps_match_equations_6_to_20_by_hand(w_bar0):
    ctrl = _hybrid(replace(GAINS, w_bar0=w_bar0))
    samples = _samples()
    us, states = _run(ctrl, samples)
    expected = _by_hand(ctrl, samples, w_bar0)
    for k, (u, s, e) in enumerate(zip(us, states, expected, strict=True)):
        for name in ("q_tilde", "w_bar", "w", "alpha_hat", "delta_hat"):
            _assert_close(getattr(s, name), e[name], f"sample {k}: {name}", atol=1e-15)
        for name in ("I_d", "I_p", "I_p_dot", "I_tilde", "u"):
            _assert_close(getattr(s, name), e[name], f"sample {k}: {name}", rtol=1e-11)
        _assert_close(u, e["u"], f"sample {k}: returned u", rtol=1e-11)
    assert states[-1].k == 2 and not np.array_equal(states[-1].alpha_hat, ctrl.alpha_hat0)


def test_adaptation_weights_scale_each_parameters_update_of_eq_9_by_hand():
    """σW of (9) with W = diag(w) > 0 per parameter: the two steps against the by-hand
    transcription, and each α̂ entry's move from α̂(0) (inside Π) is w_j × the W = I move."""
    p = _arm()[1].m_total
    w = np.linspace(0.05, 1.0, p)
    ctrl = _hybrid(replace(GAINS, adaptation_weights=w, projection_margin=50.0))
    plain = _hybrid(replace(GAINS, projection_margin=50.0))
    samples = _samples()
    _, states = _run(ctrl, samples)
    expected = _by_hand(ctrl, samples)
    for k, (s, e) in enumerate(zip(states, expected, strict=True)):
        _assert_close(s.alpha_hat, e["alpha_hat"], f"sample {k}: alpha_hat", atol=1e-15)
        _assert_close(s.I_d, e["I_d"], f"sample {k}: I_d", rtol=1e-11)
    _, plain_states = _run(plain, samples[:2])
    moved = states[1].alpha_hat - ctrl.alpha_hat0
    plain_moved = plain_states[1].alpha_hat - plain.alpha_hat0
    assert np.count_nonzero(plain_moved) >= p // 2
    _assert_close(moved, w * plain_moved, "one step: (σW)_j = w_j σ", rtol=1e-12, atol=1e-300)
    with pytest.raises(ConfigError, match="adaptation_weights"):
        _hybrid(replace(GAINS, adaptation_weights=np.ones(p + 1)))
    with pytest.raises(ConfigError, match="adaptation_weights"):
        replace(GAINS, adaptation_weights=np.zeros(p))


def test_w_bar0_zero_w_gives_w0_zero_and_zero_kicks_I_d_by_gamma4_Gamma_q_tilde0():
    t0, q0, I0 = _samples()[0]
    a = LawStepper(_hybrid(replace(GAINS, w_bar0="zero_w")))
    b = LawStepper(_hybrid(replace(GAINS, w_bar0="zero")))
    a.reset(t0, q0, I0)
    b.reset(t0, q0, I0)
    q_tilde0 = q0 - TRAJ.evaluate(t0)[0]
    g = GAINS.gamma
    _assert_close(a.state.w, 0.0 * q_tilde0, "w(0) with zero_w", atol=1e-15)
    _assert_close(a.state.I_p_dot, np.zeros(2), "İ_p(0) with zero_w", atol=1e-15)
    _assert_close(b.state.w, g**2 * q_tilde0, "w(0) with w̄(0) = 0")
    kick = -(g**4) * np.array([0.5, 0.8]) * q_tilde0
    _assert_close(b.state.I_d - a.state.I_d, kick, "I_d kick −γ⁴Γq̃(0)", rtol=1e-10)


def test_filter_8_matches_the_continuous_solution_along_a_smooth_error():
    """Exact FOH discretisation: within O(Ts²) of the ODE solution for a smooth q̃(t)."""
    _, reg, act = _arm()
    Ts, N = 2e-4, 400
    ctrl = LawStepper(HybridAdaptiveRobust(reg, act, replace(GAINS, sigma=0.0), TRAJ, Ts))

    def err(t):
        return np.array([0.05 * np.sin(3.0 * t), 0.02 * np.cos(2.0 * t)])

    ctrl.reset(0.0, TRAJ.evaluate(0.0)[0] + err(0.0), np.zeros(2))
    w_bar = [ctrl.state.w_bar.copy()]
    for k in range(1, N + 1):
        ctrl.step(k * Ts, TRAJ.evaluate(k * Ts)[0] + err(k * Ts), np.zeros(2))
        w_bar.append(ctrl.state.w_bar.copy())
    g = GAINS.gamma
    sol = solve_ivp(
        lambda t, x: -2 * g * x - 2 * g**3 * err(t),
        (0.0, N * Ts),
        w_bar[0],
        t_eval=np.arange(N + 1) * Ts,
        rtol=1e-12,
        atol=1e-14,
    )
    worst = np.max(np.abs(np.array(w_bar) - sol.y.T))
    scale = np.max(np.abs(sol.y))
    assert worst < 1e-6 * scale, f"w̄ vs ODE: max error {worst:.3e} (scale {scale:.3e})"


def test_I_p_dot_equals_2_gamma3_Gamma_w_and_the_derivative_of_I_p():
    """(15): İ_p = 2γ³Γw equals dI_p/dt and γ²Γ(γ²q̃̇ − ẇ) along a smooth q(t), Ts small."""
    _, reg, act = _arm()
    Ts, N = 1e-5, 60
    ctrl = LawStepper(HybridAdaptiveRobust(reg, act, replace(GAINS, sigma=0.0), TRAJ, Ts))
    err = [(0.05, 3.0), (0.02, 2.0)]

    def q_of(t):
        return TRAJ.evaluate(t)[0] + np.array([a * np.sin(f * t + 0.3) for a, f in err])

    def q_tilde_dot(t):
        return np.array([a * f * np.cos(f * t + 0.3) for a, f in err])

    ctrl.reset(0.0, q_of(0.0), np.zeros(2))
    I_p, I_p_dot, w = [], [], []
    for k in range(1, N + 1):
        ctrl.step(k * Ts, q_of(k * Ts), np.zeros(2))
        I_p.append(ctrl.state.I_p.copy())
        I_p_dot.append(ctrl.state.I_p_dot.copy())
        w.append(ctrl.state.w.copy())
    I_p, I_p_dot, w = map(np.array, (I_p, I_p_dot, w))
    g, Gam = GAINS.gamma, np.array([0.5, 0.8])
    fd_I_p = (I_p[2:] - I_p[:-2]) / (2 * Ts)
    fd_w = (w[2:] - w[:-2]) / (2 * Ts)
    t_mid = (np.arange(2, N) * Ts)[:, None]
    qtd = np.array([q_tilde_dot(t) for t in t_mid[:, 0]])
    via_w_dot = g**2 * Gam * (g**2 * qtd - fd_w)
    scale = np.max(np.abs(I_p_dot))
    for what, val in (("dI_p/dt", fd_I_p), ("γ²Γ(γ²q̃̇ − ẇ)", via_w_dot)):
        worst = np.max(np.abs(val - I_p_dot[1:-1]))
        assert worst < 1e-6 * scale, f"İ_p vs {what}: {worst:.3e} (scale {scale:.3e})"


def test_projection_clips_alpha_hat_to_the_box():
    """Π narrow (±1e-6 about α̂(0)) and σ large: the update leaves Π and is clipped (11)."""
    ctrl0 = _hybrid()
    alpha0 = ctrl0.alpha_hat0
    gains = replace(GAINS, sigma=50.0, theta_min=alpha0 - 1e-6, theta_max=alpha0 + 1e-6)
    ctrl = _hybrid(gains)
    samples = _samples()
    _, states = _run(ctrl, samples)
    expected = _by_hand(ctrl, samples)
    for k in (1, 2):
        e = expected[k]
        clipped = (e["unprojected"] < ctrl.theta_min) | (e["unprojected"] > ctrl.theta_max)
        assert clipped.sum() >= 3, f"sample {k}: only {clipped.sum()} components clipped"
        _assert_close(states[k].alpha_hat, e["alpha_hat"], f"sample {k}: α̂", atol=1e-15)
        on_face = np.isin(states[k].alpha_hat, [*ctrl.theta_min, *ctrl.theta_max])
        assert np.all(on_face[clipped]), "clipped components must lie exactly on a face"
        assert np.all(
            (ctrl.theta_min <= states[k].alpha_hat) & (states[k].alpha_hat <= ctrl.theta_max)
        )
        _assert_close(states[k].u, e["u"], f"sample {k}: u", rtol=1e-11)


def test_voltage_with_boundary_layer_matches_sat():
    ctrl = _hybrid(replace(GAINS, boundary_layer=0.4))
    samples = _samples()
    us, _ = _run(ctrl, samples)
    expected = _by_hand(ctrl, samples)
    I_tilde = [e["I_tilde"] for e in expected]
    assert any(np.any(np.abs(x) < 0.4) for x in I_tilde), "no component inside the layer"
    for k, (u, e) in enumerate(zip(us, expected, strict=True)):
        _assert_close(u, e["u"], f"sample {k}: u with sat(Ĩ/ε)", rtol=1e-11)


def test_voltage_saturation_clips_to_the_voltage_limit():
    big = replace(GAINS, delta_hat0=(1e-4, 200.0, 300.0))
    free, clipped = _hybrid(big), _hybrid(replace(big, saturate_voltage=True))
    samples = _samples()
    u_free, _ = _run(free, samples)
    u_clip, _ = _run(clipped, samples)
    limit = _arm()[2].voltage_limit
    assert max(np.max(np.abs(u)) for u in u_free) > limit.max(), "case must saturate"
    for k, (a, b) in enumerate(zip(u_free, u_clip, strict=True)):
        _assert_close(b, np.clip(a, -limit, limit), f"sample {k}: saturated u")


def test_delta_hat_never_decreases_and_follows_euler():
    ctrl = _hybrid()
    samples = _samples()
    _, states = _run(ctrl, samples)
    d = np.array([s.delta_hat for s in states])
    assert np.all(np.diff(d, axis=0) >= 0.0), f"δ̂ decreased: {d}"
    assert np.all(d[-1] > d[0]), f"δ̂ did not move: {d}"


def test_repeated_step_at_the_same_sample_advances_nothing():
    ctrl = LawStepper(_hybrid())
    (t0, q0, I0), (t1, q1, I1) = _samples()[:2]
    ctrl.reset(t0, q0, I0)
    u1 = ctrl.step(t1, q1, I1).copy()
    snapshot = ctrl.log()
    u1_again = ctrl.step(t1, q1, I1)
    _assert_close(u1_again, u1, "re-query u", rtol=0.0)
    for key, value in ctrl.log().items():
        _assert_close(value, snapshot[key], f"re-query {key}", rtol=0.0)
    assert ctrl.state.k == 1


def test_hybrid_uses_only_nominal_actuator_values():
    _, reg, act = _arm()
    samples = _samples()
    u_a, _ = _run(HybridAdaptiveRobust(reg, act, GAINS, TRAJ, TS), samples)
    u_b, _ = _run(HybridAdaptiveRobust(reg, act.nominal(), GAINS, TRAJ, TS), samples)
    other_truth = act.with_true(L_scale=3.0, R_scale=0.2, Ke_scale=2.0, KN=[5.0, 7.0])
    u_c, _ = _run(HybridAdaptiveRobust(reg, other_truth, GAINS, TRAJ, TS), samples)
    for k in range(3):
        _assert_close(u_b[k], u_a[k], f"sample {k}: actuators vs actuators.nominal()", rtol=0)
        _assert_close(u_c[k], u_a[k], f"sample {k}: other true values", rtol=0)


# ------------------------------------------------------------------ projection set Π


def test_projection_set_from_nominal_model_with_margin_and_block_floor():
    robot, reg, act = _arm()
    ctrl = _hybrid()
    alpha0 = reg.alpha_ak(robot, act.nominal())
    _assert_close(ctrl.alpha_hat0, alpha0, "α̂(0) = α_ak(nominal URDF, J0, KN0)")
    floor = np.concatenate([np.full(sl.stop - sl.start, 0.1 * np.max(np.abs(alpha0[sl])))
                            for sl in reg.row_slices])  # fmt: skip
    _assert_close(ctrl.theta_min, alpha0 - np.abs(alpha0) - floor, "θ_min")
    _assert_close(ctrl.theta_max, alpha0 + np.abs(alpha0) + floor, "θ_max")
    assert np.all(ctrl.theta_max > ctrl.theta_min), "every interval non-empty"
    lo, hi = projection_set(reg, act, replace(GAINS, projection_margin=0.5, projection_floor=0.01))[
        1:
    ]
    _assert_close(hi - lo, 2 * (0.5 * np.abs(alpha0) + 0.01), "explicit margin and floor")


def test_projection_set_uses_the_nominal_robot_given():
    robot, reg, act = _arm()
    heavy = robot.model.copy()
    for i in range(1, heavy.njoints):
        inertia = heavy.inertias[i]
        heavy.inertias[i] = pin.Inertia(2.0 * inertia.mass, inertia.lever, 2.0 * inertia.inertia)
    ctrl = HybridAdaptiveRobust(reg, act, GAINS, TRAJ, TS, nominal_robot=heavy)
    _assert_close(ctrl.alpha_hat0, reg.alpha_ak(heavy, act.nominal()), "α̂(0) of the heavy arm")
    assert not np.allclose(ctrl.alpha_hat0, reg.alpha_ak(robot, act.nominal()))


# ------------------------------------------------------------------ projection properties


def _random_box(rng, p=12):
    lo = rng.normal(size=p)
    hi = lo + rng.uniform(0.1, 2.0, p)
    return lo, hi


def _random_in_box(rng, lo, hi, on_boundary=0.4):
    p = rng.uniform(lo, hi)
    face = rng.random(lo.size)
    p = np.where(face < on_boundary / 2, lo, p)
    return np.where(face > 1 - on_boundary / 2, hi, p)


def test_proj_properties_2_and_3_on_random_inputs(rng):
    worst2 = worst3 = -np.inf
    for _ in range(2000):
        lo, hi = _random_box(rng)
        p, p_star = _random_in_box(rng, lo, hi), _random_in_box(rng, lo, hi, 0.0)
        y = rng.normal(size=lo.size) * rng.uniform(0.1, 10.0)
        Lam = np.diag(rng.uniform(0.1, 5.0, lo.size))
        proj = project(p, y, lo, hi)
        worst2 = max(worst2, np.linalg.norm(proj) - np.linalg.norm(y))
        assert np.all(np.abs(proj) <= np.abs(y)), "component-wise |Proj_i| ≤ |y_i|"
        lhs = -(p - p_star) @ Lam @ proj
        rhs = -(p - p_star) @ Lam @ y
        worst3 = max(worst3, rhs - lhs)
    assert worst2 <= 0.0, f"property 2: ‖Proj(p, y)‖ − ‖y‖ reached {worst2:.3e}"
    assert worst3 <= 1e-12, f"property 3: rhs − lhs reached {worst3:.3e}"


def test_proj_zeroes_exactly_the_outward_components_of_eq_11():
    lo, hi = np.zeros(4), np.ones(4)
    p = np.array([1.0, 1.0, 0.0, 0.0])
    y = np.array([1.0, -1.0, -1.0, 1.0])  # out, in, out, in
    _assert_close(project(p, y, lo, hi), [0.0, -1.0, 0.0, 1.0], "Proj on the faces", rtol=0)
    _assert_close(project([0.5] * 4, y, lo, hi), y, "Proj inside Π", rtol=0)


def test_box_projection_keeps_alpha_hat_in_the_box_and_is_non_expansive(rng):
    for _ in range(500):
        lo, hi = _random_box(rng)
        p = _random_in_box(rng, lo, hi)
        p_star = _random_in_box(rng, lo, hi, 0.0)
        lam = rng.uniform(0.1, 5.0, lo.size)
        for _ in range(20):  # property 1 along a random walk of updates
            x = p + rng.normal(size=lo.size)
            new = box_project(x, lo, hi)
            assert np.all((lo <= new) & (new <= hi)), "property (1): clip(x) ∈ Π"
            assert np.linalg.norm(new - p) <= np.linalg.norm(x - p) + 1e-15, "(2) non-expansive"
            assert lam @ (new - p_star) ** 2 <= lam @ (x - p_star) ** 2 + 1e-12, "(3) Λ-distance"
            p = new
    x = rng.normal(size=5)
    assert box_project(x, -np.ones(5), np.ones(5), out=x) is x, "in place when out=p"


def test_alpha_hat_of_the_controller_stays_in_the_box(rng):
    ctrl = LawStepper(
        _hybrid(replace(GAINS, sigma=200.0, projection_margin=0.05, projection_floor=1e-3))
    )
    t0, q0, I0 = _samples()[0]
    ctrl.reset(t0, q0, I0)
    for k in range(1, 60):
        t = t0 + k * TS
        ctrl.step(t, TRAJ.evaluate(t)[0] + rng.normal(scale=0.05, size=2), rng.normal(size=2))
        a = ctrl.state.alpha_hat
        assert np.all((ctrl.theta_min <= a) & (a <= ctrl.theta_max)), f"α̂ left Π at k = {k}"


# ------------------------------------------------------------------ output feedback


def test_redesign_step_takes_position_and_current_only():
    # a law is a pure map: no step of its own; update sees only the declared inputs
    assert not hasattr(HybridAdaptiveRobust, "step")
    params = list(inspect.signature(HybridAdaptiveRobust.update).parameters)
    assert params == ["self", "ops", "x", "y", "r", "p", "first"], params
    assert HybridAdaptiveRobust.inputs == ("q", "I")
    assert _hybrid().needs_velocity is False
    assert Su1995(*_arm()[1:], GAINS, TRAJ, TS, velocity="difference").inputs == ("q", "I")


def test_two_plants_with_the_same_samples_but_different_velocities_give_the_same_u():
    """Plant B = plant A + c·sin(2πx), x = (t − t0)/Ts: the same samples, q̇ differs by 2πc/Ts.

    Ts = 2⁻¹⁰ s and t0 = 0.25 s are exact in binary, so x is an exact integer at every sample
    and sin(2π(x − round(x))) is exactly 0 there: the samples are bit-for-bit equal.
    """
    c, N, Ts, t0 = 1e-3, 12, 2.0**-10, 0.25

    def q_a(t):
        return TRAJ.evaluate(t)[0] + np.array([0.02 * np.sin(5 * t), -0.01 * np.cos(4 * t)])

    def q_b(t):
        x = (t - t0) / Ts
        return q_a(t) + c * np.sin(2 * np.pi * (x - np.round(x)))

    def qdot(f, t, h=1e-7):
        return (f(t + h) - f(t - h)) / (2 * h)

    times = t0 + Ts * np.arange(N)
    assert np.all(np.round((times - t0) / Ts) == np.arange(N))
    currents = [np.array([0.3 * np.cos(k), -0.2 * np.sin(k)]) for k in range(N)]
    np.testing.assert_array_equal([q_a(t) for t in times], [q_b(t) for t in times])
    assert np.min(np.abs(qdot(q_a, t0) - qdot(q_b, t0))) > 1.0, "velocities must differ"

    def run(law, f, velocity):
        ctrl = LawStepper(law)
        ctrl.reset(t0, f(t0), currents[0])
        out = []
        for t, I in zip(times, currents, strict=True):
            args = (qdot(f, t),) if velocity else ()
            out.append(ctrl.step(t, f(t), I, *args).copy())
        return np.array(out)

    _, reg, act = _arm()
    u_a = run(_hybrid(Ts=Ts), q_a, False)
    u_b = run(_hybrid(Ts=Ts), q_b, False)
    np.testing.assert_array_equal(u_a, u_b, err_msg="redesign: u must depend on samples only")
    s_a = run(Su1995(reg, act, GAINS, TRAJ, Ts), q_a, True)
    s_b = run(Su1995(reg, act, GAINS, TRAJ, Ts), q_b, True)
    assert np.max(np.abs(s_a - s_b)) > 1e-3, "su1995 (measured q̇) must see the difference"


# ------------------------------------------------------------------ baselines


def test_su1995_voltage_uses_exact_I_d_dot_by_hand():
    _, reg, act = _arm()
    ctrl = LawStepper(Su1995(reg, act, GAINS, TRAJ, TS))
    samples = _samples()
    q_dots = [np.array([0.3, -0.1]), np.array([0.32, -0.12]), np.array([0.28, -0.15])]
    ctrl.reset(*samples[0])
    ctrl.step(*samples[0], q_dots[0])
    ref = _by_hand(ctrl.law, samples)  # the embedded part (6)–(11) is the redesign's
    g, Gam = GAINS.gamma, np.array([0.5, 0.8])
    for k in (1, 2):
        t, q, I = samples[k]
        u = ctrl.step(t, q, I, q_dots[k])
        s, e = ctrl.state, ref[k]
        _assert_close(s.I_d, e["I_d"], f"sample {k}: I_d (6)", rtol=1e-11)
        _assert_close(s.alpha_hat, e["alpha_hat"], f"sample {k}: α̂", atol=1e-15)
        _, qd_dot, qd_ddot, qd_dddot = TRAJ.evaluate(t)
        q_tilde_dot = q_dots[k] - qd_dot
        w_dot = -2 * g * e["w"] + g**2 * q_tilde_dot
        z = q_tilde_dot - e["w"] / g + GAINS.kappa * e["q_tilde"] / g
        phi = reg.phi_a(q, qd_dot, qd_ddot)
        alpha_dot = -GAINS.sigma * phi.T @ z  # Π wide: no component on a face
        phi_dot = reg.phi_a_dot(q, q_dots[k], qd_dot, qd_ddot, qd_dddot)
        I_d_dot = (
            phi_dot @ e["alpha_hat"]
            + phi @ alpha_dot
            - g**2 * Gam * (w_dot + GAINS.kappa * q_tilde_dot)
        )
        _assert_close(s.I_d_dot, I_d_dot, f"sample {k}: İ_d", rtol=1e-11)
        I_tilde = I - e["I_d"]
        norms = [np.linalg.norm(x) for x in (I_d_dot, e["I_d"], q_dots[k])]
        rho = s.delta_hat @ norms
        u_ref = act.L0 * I_d_dot + act.R0 * e["I_d"] + act.Ke0 * q_dots[k] - rho * np.sign(I_tilde)
        _assert_close(u, u_ref, f"sample {k}: su1995 u", rtol=1e-11)
        step = TS * np.array(GAINS.eta) * norms * np.linalg.norm(I_tilde)
        _assert_close(s.delta_hat_step, step, f"sample {k}: Ts·dδ̂/dt with ‖İ_d‖, ‖I_d‖, ‖q̇‖")


def test_su1995_I_d_dot_is_the_derivative_of_I_d_along_a_smooth_motion():
    _, reg, act = _arm()
    Ts, N = 1e-5, 40
    ctrl = LawStepper(Su1995(reg, act, replace(GAINS, sigma=0.0), TRAJ, Ts))

    def q_of(t):
        return TRAJ.evaluate(t)[0] + np.array([0.05 * np.sin(3 * t), 0.02 * np.cos(2 * t)])

    def qdot_of(t):
        qd = TRAJ.evaluate(t)[1]
        return qd + np.array([0.15 * np.cos(3 * t), -0.04 * np.sin(2 * t)])

    ctrl.reset(0.0, q_of(0.0), np.zeros(2))
    I_d, I_d_dot = [], []
    for k in range(N):
        ctrl.step(k * Ts, q_of(k * Ts), np.zeros(2), qdot_of(k * Ts))
        I_d.append(ctrl.state.I_d.copy())
        I_d_dot.append(ctrl.state.I_d_dot.copy())
    I_d, I_d_dot = np.array(I_d), np.array(I_d_dot)
    fd = (I_d[2:] - I_d[:-2]) / (2 * Ts)
    scale = np.max(np.abs(I_d_dot))
    worst = np.max(np.abs(fd - I_d_dot[1:-1]))
    assert worst < 1e-5 * scale, f"İ_d vs finite difference: {worst:.3e} (scale {scale:.3e})"


def test_su1995_difference_mode_ignores_the_given_velocity():
    _, reg, act = _arm()
    samples = _samples()
    diff_a = LawStepper(Su1995(reg, act, GAINS, TRAJ, TS, velocity="difference"))
    diff_b = LawStepper(Su1995(reg, act, GAINS, TRAJ, TS, velocity="difference"))
    measured = LawStepper(Su1995(reg, act, GAINS, TRAJ, TS))
    for c in (diff_a, diff_b, measured):
        c.reset(*samples[0])
    q_prev = samples[0][1]
    for t, q, I in samples[1:]:
        u_a = diff_a.step(t, q, I, np.array([100.0, -100.0]))
        u_b = diff_b.step(t, q, I)
        u_m = measured.step(t, q, I, (q - q_prev) / TS)
        np.testing.assert_array_equal(u_a, u_b)
        _assert_close(u_a, u_m, "difference mode = measured (q_k − q_{k−1})/Ts", rtol=1e-12)
        _assert_close(diff_a.state.q_dot, (q - q_prev) / TS, "backward difference")
        q_prev = q
    with pytest.raises(ValueError, match="q_dot_meas"):
        measured.step(samples[2][0] + TS, samples[2][1], samples[2][2])


def test_computed_torque_I_d_times_KN_equals_rnea_of_the_true_model(rng):
    robot, _, act = _arm()
    true = act.with_true(KN=[1.3, 0.7], J=[0.08, 0.02], L_scale=1.2, R_scale=0.9, Ke_scale=1.1)
    ctrl = LawStepper(ComputedTorque(robot, true, TRAJ, TS))
    model = robot.model.copy()
    model.armature = np.array([0.08, 0.02])
    data = model.createData()
    ctrl.reset(T0, TRAJ.evaluate(T0)[0], np.zeros(2))
    wc = 0.2 / TS
    for k in range(1, 6):
        t = T0 + k * TS
        q_d, qd_dot, qd_ddot, _ = TRAJ.evaluate(t)
        q, q_dot, I = q_d + rng.normal(scale=0.05, size=2), rng.normal(size=2), rng.normal(size=2)
        u = ctrl.step(t, q, I, q_dot)
        a = qd_ddot - 40.0 * (q_dot - qd_dot) - 400.0 * (q - q_d)
        tau = pin.rnea(model, data, robot.to_pin_q(q), q_dot, a)
        _assert_close(ctrl.state.I_d * true.KN, tau, f"sample {k}: K_N I_d = rnea_true")
        u_ref = true.R * ctrl.state.I_d + true.Ke * q_dot + true.L * wc * (ctrl.state.I_d - I)
        _assert_close(u, u_ref, f"sample {k}: current loop u")
    assert ctrl.theta_min.size == 0 and ctrl.log()["alpha_hat"].shape == (0,)
    assert ctrl.log()["delta_hat"].shape == (0,)


def test_hybrid_fixed_keeps_alpha_hat_and_delta_hat_constant():
    _, reg, act = _arm()
    ctrl = hybrid_fixed(reg, act, GAINS, TRAJ, TS)
    assert ctrl.name == "hybrid_fixed" and isinstance(ctrl, HybridAdaptiveRobust)
    assert ctrl.gains.sigma == 0.0 and np.all(ctrl.gains.eta == 0.0)
    _, states = _run(ctrl, _samples())
    _assert_close(states[-1].alpha_hat, ctrl.alpha_hat0, "α̂ fixed", rtol=0)
    _assert_close(states[-1].delta_hat, GAINS.delta_hat0, "δ̂ fixed", rtol=0)


def test_registry_and_protocol():
    robot, reg, act = _arm()
    assert available_laws()[:4] == ("hybrid", "su1995", "computed_torque", "hybrid_fixed")
    ctx = LawContext(robot, reg, act, TRAJ, TS)
    gains = GAINS.to_dict()
    made = [build_law(name, gains, ctx) for name in ("hybrid", "su1995")]
    made += [build_law("computed_torque", {}, ctx), build_law("hybrid_fixed", gains, ctx)]
    assert [type(c) for c in made] == [HybridAdaptiveRobust, Su1995, ComputedTorque] + [
        HybridAdaptiveRobust
    ]
    t0, q0, I0 = _samples()[0]
    for law in made:
        assert not isinstance(law, Controller) and not hasattr(law, "state"), "a law is pure"
        ctrl = LawStepper(law)
        assert isinstance(ctrl, Controller), ctrl
        ctrl.reset(t0, q0, I0)
        log = ctrl.log()
        assert set(log) == {"I_des", "alpha_hat", "delta_hat"}
        assert log["I_des"].shape == (2,)
        log["I_des"][:] = 1e9  # a copy: the state is untouched
        assert not np.any(ctrl.state.I_d == 1e9)
    assert [c.needs_velocity for c in made] == [False, True, True, False]
    first = LawStepper(made[0])
    first.reset(t0, q0, I0)
    assert first.log()["alpha_hat"].shape == made[0].theta_min.shape == (reg.m_total,)
    with pytest.raises(RuntimeError, match="reset"):
        LawStepper(HybridAdaptiveRobust(reg, act, GAINS, TRAJ, TS)).step(0.0, q0, I0)


# ------------------------------------------------------------------ gains and their checks


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("kappa", {"kappa": -1.0}),
        ("gamma", {"gamma": 0.0}),
        ("Gamma", {"Gamma": [1.0, -1.0]}),
        ("sigma", {"sigma": -0.1}),
        ("eta", {"eta": (1.0, 2.0)}),
        ("delta_hat0", {"delta_hat0": (1.0, -1.0, 0.0)}),
        ("boundary_layer", {"boundary_layer": 0.0}),
        ("projection_margin", {"projection_margin": float("nan")}),
        ("saturate_voltage", {"saturate_voltage": "yes"}),
        ("w_bar0", {"w_bar0": "w"}),
        ("theta_min", {"theta_min": [1.0, 2.0], "theta_max": [0.0, 3.0]}),
    ],
)
def test_gain_validation_names_the_field(field, kwargs):
    with pytest.raises(ConfigError, match=f"HybridGains.{field}"):
        HybridGains(**kwargs)


def test_gain_construction_errors_at_the_controller():
    _, reg, act = _arm()
    p = reg.m_total
    with pytest.raises(ConfigError, match="Gamma: 3 values for 2 joints"):
        HybridAdaptiveRobust(reg, act, replace(GAINS, Gamma=[1.0, 2.0, 3.0]), TRAJ, TS)
    with pytest.raises(ConfigError, match="alpha_hat0"):
        HybridAdaptiveRobust(reg, act, replace(GAINS, alpha_hat0=np.ones(p + 1)), TRAJ, TS)
    with pytest.raises(ConfigError, match=r"alpha_hat0\[0\].*outside"):
        HybridAdaptiveRobust(
            reg, act, replace(GAINS, alpha_hat0=np.full(p, 5.0), theta_max=np.zeros(p)), TRAJ, TS
        )
    with pytest.raises(ConfigError, match="Ts"):
        HybridAdaptiveRobust(reg, act, GAINS, TRAJ, 0.0)
    with pytest.raises(ConfigError, match="trajectory has 3 joints"):
        HybridAdaptiveRobust(reg, act, GAINS, Sinusoid(0.0, 0.1, 1.0, n=3), TS)
    with pytest.raises(ConfigError, match="velocity"):
        Su1995(reg, act, GAINS, TRAJ, TS, velocity="estimated")
    with pytest.raises(ConfigError, match="Kp"):
        ComputedTorque(_arm()[0], act, TRAJ, TS, Kp=-1.0)
    with pytest.raises(ConfigError, match="HybridGains.foo"):
        HybridGains.from_dict({"foo": 1.0})
    with pytest.raises(ConfigError, match="gamma or gamma_sq"):
        HybridGains.from_dict({"gamma": 1.0, "gamma_sq": 1.0})


def test_gamma_sq_helpers():
    g = HybridGains.from_gamma_sq(30.0, kappa=8.0)
    assert g.gamma == pytest.approx(math.sqrt(30.0), rel=1e-15)
    assert g.gamma_sq == pytest.approx(30.0, rel=1e-14)
    assert HybridGains.from_dict({"gamma_sq": 49.0}).gamma == pytest.approx(7.0, rel=1e-15)
    back = HybridGains.from_dict(GAINS.to_dict())
    for key, value in GAINS.to_dict().items():
        assert back.to_dict()[key] == value, key


def test_theorem_conditions_flag_the_paper_gains_as_a_warning():
    report = theorem_conditions(HybridGains.from_gamma_sq(30.0, kappa=8.0))
    assert report["ok"] is False and report["level"] == "warning"
    c1 = report["conditions"][0]
    assert c1["holds"] is False and c1["rhs"] == 8.0
    assert c1["lhs"] == pytest.approx(math.sqrt(30.0))
    assert "5.477" in c1["message"] and "8" in c1["message"]
    good = theorem_conditions(HybridGains(kappa=2.0, gamma=3.0))
    assert good["ok"] is True and good["level"] == "ok"
    assert theorem_conditions(HybridGains(kappa=0.5, gamma=0.9))["ok"] is False  # γ < 1
