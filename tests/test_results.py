"""SimResult metrics on hand-built runs with known values, save/load, and figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rledctl.errors import ConfigError
from rledctl.sim.plots import plot_tracking_error, write_figures
from rledctl.sim.results import SimResult

N = 401  # t = 0, 0.01, ..., 4 s


def _result(p: int = 3, with_delta: bool = True, **overrides) -> SimResult:
    """Two joints; q̃ = (0.1, −0.2) rad for t < 3 s and (0.05, 0.0) rad after."""
    t = np.linspace(0.0, 4.0, N)
    q_des = np.column_stack([np.sin(t), np.cos(t)])
    q_tilde = np.where((t < 3.0)[:, None], [0.1, -0.2], [0.05, 0.0])
    u = np.column_stack([np.where(np.arange(N) % 2 == 0, 1.0, -1.0), np.full(N, -3.0)])
    fields = dict(
        t=t,
        q=q_des + q_tilde,
        q_des=q_des,
        I=np.column_stack([0.5 * np.ones(N), -2.5 * np.ones(N)]),
        I_des=np.zeros((N, 2)),
        u=u,
        alpha_hat=np.tile(np.linspace(0.0, 1.0, p), (N, 1)),
        delta_hat=np.cumsum(np.ones((N, 3)), axis=0) if with_delta else None,
        theta_min=np.zeros(p),
        theta_max=np.ones(p),
        joint_names=("shoulder", "elbow"),
        info={
            "robot": "two_link",
            "controller": "hybrid",
            "backend": "python",
            "Ts": 1e-4,
            "log_every": 100,
            "status": "ok",
            "divergence": None,
            "wall_time_s": 1.25,
        },
    )
    fields.update(overrides)
    return SimResult(**fields)


def test_rms_and_max_of_piecewise_constant_error_over_windows() -> None:
    m = _result().metrics
    n_early = int(np.sum(np.linspace(0.0, 4.0, N) < 3.0))  # 300 samples at the first value
    rms = np.sqrt(
        (n_early * np.array([0.1, 0.2]) ** 2 + (N - n_early) * np.array([0.05, 0]) ** 2) / N
    )
    np.testing.assert_allclose(m["rms_q_tilde"], rms, rtol=1e-12)
    np.testing.assert_allclose(m["max_abs_q_tilde"], [0.1, 0.2], rtol=1e-12)
    # last quarter: t ≥ 0 + 0.75·4 = 3 s, where q̃ = (0.05, 0).
    np.testing.assert_allclose(m["rms_q_tilde_last_quarter"], [0.05, 0.0], atol=1e-15)
    np.testing.assert_allclose(m["max_abs_q_tilde_last_quarter"], [0.05, 0.0], atol=1e-15)
    # first second: q̃ = (0.1, −0.2) throughout.
    np.testing.assert_allclose(m["rms_q_tilde_first_second"], [0.1, 0.2], rtol=1e-12)


def test_voltage_current_and_total_variation_metrics() -> None:
    m = _result().metrics
    assert m["max_abs_u"] == [1.0, 3.0] and m["max_abs_u_overall"] == 3.0
    assert m["max_abs_I"] == [0.5, 2.5] and m["max_abs_I_overall"] == 2.5
    # u_1 alternates ±1: each step moves by 2 V; u_2 is constant.
    assert m["total_variation_u"] == [2.0 * (N - 1), 0.0]
    assert m["status"] == "ok" and m["t_end"] == 4.0
    assert m["wall_time_s"] == 1.25 and m["n_samples"] == N
    assert m["joint_names"] == ["shoulder", "elbow"]


def test_alpha_in_pi_true_inside_with_slack_and_false_outside() -> None:
    assert _result().metrics["alpha_in_Pi"] is True
    a = np.tile([0.0, 0.5, 1.0 + 1e-13], (N, 1))
    assert _result(alpha_hat=a).metrics["alpha_in_Pi"] is True
    a = a.copy()
    a[200, 0] = -1e-9
    assert _result(alpha_hat=a).metrics["alpha_in_Pi"] is False
    assert _result(p=0).metrics["alpha_in_Pi"] is None


def test_delta_hat_nondecreasing_flag() -> None:
    assert _result().metrics["delta_hat_nondecreasing"] is True
    d = np.cumsum(np.ones((N, 3)), axis=0)
    d[100, 2] -= 5.0
    assert _result(delta_hat=d).metrics["delta_hat_nondecreasing"] is False
    r = _result(with_delta=False)
    assert r.delta_hat.shape == (N, 0) and r.metrics["delta_hat_nondecreasing"] is None


def test_metrics_are_strict_json() -> None:
    json.dumps(_result().metrics, allow_nan=False)
    q = _result().q.copy()
    q[-1, 0] = np.nan  # a diverged run may log a NaN last sample
    m = _result(q=q, info={"status": "diverged"}).metrics
    json.dumps(m, allow_nan=False)
    assert m["status"] == "diverged" and m["max_abs_q_tilde"][0] is None


def test_shape_mismatch_is_rejected() -> None:
    with pytest.raises(ValueError, match="I_des"):
        _result(I_des=np.zeros((N, 3)))
    with pytest.raises(ValueError, match="theta_max"):
        _result(theta_max=np.ones(2))


def test_save_then_load_gives_identical_arrays_and_info(tmp_path: Path) -> None:
    r = _result(info={**_result().info, "divergence": {"t": 3.5, "cause": "NaN in q"}})
    out = r.save(tmp_path / "run")
    assert {p.name for p in out.iterdir()} == {
        "results.npz",
        "metrics.json",
        "info.json",
        "signals.csv",
        "manifest.json",
    }
    back = SimResult.load(out)
    for name in ("t", "q", "q_des", "I", "I_des", "u", "alpha_hat", "delta_hat"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    np.testing.assert_array_equal(back.theta_min, r.theta_min)
    np.testing.assert_array_equal(back.theta_max, r.theta_max)
    assert back.joint_names == r.joint_names and back.info == r.info
    assert json.loads((out / "metrics.json").read_text()) == r.metrics
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "q_shoulder", "q_elbow"] and header[-1] == "u_elbow"
    table = np.loadtxt(out / "signals.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 1:3], r.q)  # %.17g round-trips exactly


def test_load_without_results_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="results.npz"):
        SimResult.load(tmp_path)


def test_figures_are_written_one_per_joint_and_skipped_without_estimates(tmp_path: Path) -> None:
    paths = write_figures(_result(), tmp_path / "figs")
    names = [p.name for p in paths]
    assert names == [
        "fig1_tracking_error_joint1.png",
        "fig2_tracking_error_joint2.png",
        "positions.png",
        "currents.png",
        "voltages.png",
        "alpha_hat.png",
        "delta_hat.png",
    ]
    assert all(p.is_file() and p.stat().st_size > 1000 for p in paths)
    bare = write_figures(_result(p=0, with_delta=False), tmp_path / "bare")
    assert {p.name for p in bare}.isdisjoint({"alpha_hat.png", "delta_hat.png"})


def test_tracking_error_figure_rejects_a_bad_joint_index(tmp_path: Path) -> None:
    path = plot_tracking_error(_result(), 1, tmp_path / "e.png")
    assert path.stat().st_size > 1000
    with pytest.raises(IndexError):
        plot_tracking_error(_result(), 2, tmp_path / "x.png")


def test_raise_if_diverged_raises_the_divergence_with_its_time_and_cause():
    from rledctl.errors import DivergenceError
    from rledctl.sim.run import simulate
    from rledctl.sim.scenario import canonical_scenario_path, load_scenario

    scenario = load_scenario(canonical_scenario_path()).with_updates(
        simulation={"duration": 0.05, "max_current": 300.0}
    )
    result = simulate(scenario, progress=False)
    match = r"run diverged at t = .* s: \|I\| = .* A exceeds"
    with pytest.raises(DivergenceError, match=match) as e:
        result.raise_if_diverged()
    assert e.value.t == result.info["divergence"]["t"] and "max_current" in e.value.cause
    ok = simulate(scenario.with_updates(simulation={"max_current": 1e4}), progress=False)
    assert ok.raise_if_diverged() is ok
