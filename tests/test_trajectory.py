"""Trajectories: analytic derivatives, rest-to-rest waypoints, spline continuity, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rledctl.errors import ConfigError
from rledctl.model.spline import SplineTrajectory
from rledctl.model.trajectory import PointToPoint, Sinusoid, trajectory_from_config
from rledctl.model.trajectory_base import Trajectory, check_within_limits

# Central differences with step H: the Taylor remainder of (f(t+H) − f(t−H))/(2H) − f'(t) is
# H²/6·|f'''|. For the sinusoid (ω ≤ 2π rad/s) that is H²ω²/6 ≤ 6.6e-8 relative to f'; for
# a septic segment of length T ≥ 0.5 s it is at most H²/(6T²)·max|s⁽⁵⁾|/max|s⁽³⁾| ≈ 1.3e-6
# of the largest derivative (worst case k = 2 → 3). Round-off adds ε·|f|/H ≈ 1e-12. So a
# relative tolerance of 1e-5 has ~10× margin. Points within 2H of a knot or segment end are
# skipped: there the 4th derivative jumps and the remainder is O(H), not O(H²).
H = 1e-4
REL_TOL = 1e-5


def _sinusoid() -> Sinusoid:
    return Sinusoid(offset=[0.1, -0.3], amplitude=[0.5, 0.8], frequency=[1.0, 0.4], phase=[0, 1])


def _point_to_point() -> PointToPoint:
    return PointToPoint([[0.0, 0.0], [1.0, -0.5], [0.2, 0.7]], durations=[1.0, 0.5], t_start=0.3)


def _spline(degree: int = 7) -> SplineTrajectory:
    times = np.array([0.0, 0.6, 1.2, 2.0, 2.5])
    points = np.column_stack([np.sin(times), np.cos(1.3 * times) - 1.0, 0.2 * times])
    return SplineTrajectory(times, points, degree=degree)


def _knots(traj: Trajectory) -> np.ndarray:
    if isinstance(traj, PointToPoint):
        return traj.knots
    if isinstance(traj, SplineTrajectory):
        return traj.times
    return np.zeros(0)


@pytest.mark.parametrize(
    "make", [_sinusoid, _point_to_point, _spline, lambda: _spline(5)], ids=lambda f: f.__name__
)
def test_each_derivative_matches_central_difference_of_the_one_below(make) -> None:
    traj = make()
    t = np.linspace(-0.5, 3.5, 1601)
    knots = _knots(traj)
    if knots.size:
        t = t[np.min(np.abs(t[:, None] - knots[None, :]), axis=1) > 2 * H]
    d = traj.evaluate(t)
    plus, minus = traj.evaluate(t + H), traj.evaluate(t - H)
    for k in range(3):
        fd = (plus[k] - minus[k]) / (2 * H)
        scale = max(1.0, float(np.max(np.abs(d[k + 1]))))
        err = float(np.max(np.abs(fd - d[k + 1])))
        assert err <= REL_TOL * scale, f"order {k + 1}: max |fd − analytic| = {err:.3g}"


def test_scalar_time_gives_n_vectors_and_array_time_gives_n_columns() -> None:
    traj = _sinusoid()
    scalar = traj(0.37)
    assert all(a.shape == (2,) for a in scalar)
    arr = traj.evaluate(np.linspace(0, 1, 7))
    assert all(a.shape == (7, 2) for a in arr)
    np.testing.assert_allclose(arr[0][3], traj(0.5)[0])
    expected = traj.offset + traj.amplitude * np.sin(2 * np.pi * traj.frequency * 0.37 + traj.phase)
    np.testing.assert_allclose(scalar[0], expected, rtol=0, atol=1e-15)
    assert traj.duration == math.inf


def test_sinusoid_bounds_are_amplitude_times_omega_powers() -> None:
    traj = Sinusoid(offset=0.0, amplitude=[0.5, 2.0], frequency=[1.0, 0.5])
    b = traj.bounds(t_end=2.0, samples=20001)
    omega = 2 * np.pi * traj.frequency
    for k, name in enumerate(("q_d", "qd_dot", "qd_ddot", "qd_dddot")):
        np.testing.assert_allclose(b[name], traj.amplitude * omega**k, rtol=1e-6)
    assert np.vstack(list(b.values())).shape == (4, 2)


def test_point_to_point_is_at_rest_on_every_waypoint_and_holds_outside() -> None:
    traj = _point_to_point()
    q, v, a, j = traj.evaluate(traj.knots)
    np.testing.assert_allclose(q, traj.waypoints, atol=1e-15)
    for name, x in (("velocity", v), ("acceleration", a), ("jerk", j)):
        assert np.max(np.abs(x)) <= 1e-12, f"{name} at waypoints: {x}"
    before, after = traj.evaluate(np.array([-5.0, 0.29])), traj.evaluate(np.array([1.81, 9.0]))
    np.testing.assert_array_equal(before[0], traj.waypoints[[0, 0]])
    np.testing.assert_array_equal(after[0], traj.waypoints[[-1, -1]])
    assert not np.any(before[1:]) and not np.any(after[1:])
    assert traj.duration == pytest.approx(1.8)


def test_point_to_point_third_derivative_is_continuous_across_waypoints() -> None:
    traj = _point_to_point()
    eps = 1e-9
    jerk_scale = float(np.max(traj.bounds(2.0, samples=4001)["qd_dddot"]))
    for knot in traj.knots:
        left, right = traj(knot - eps)[3], traj(knot + eps)[3]
        # |q⁽⁴⁾| ≤ 840·|Δp|/T⁴ ≤ 840·1.2/0.5⁴ ≈ 1.6e4, so over 2·eps the jump is ≤ 4e-5.
        assert np.max(np.abs(right - left)) <= 1e-4, f"jerk jump at t = {knot}: {right - left}"
    assert jerk_scale > 1.0  # the segments do move


def test_point_to_point_peak_velocity_is_the_septic_value() -> None:
    traj = PointToPoint([[0.0], [2.0]], durations=[4.0])
    # max s'(τ) = 35/16 at τ = 1/2, so max q̇ = Δp/T·35/16.
    assert traj(2.0)[1][0] == pytest.approx(2.0 / 4.0 * 35.0 / 16.0, rel=1e-14)


@pytest.mark.parametrize("degree", [5, 7])
def test_spline_interpolates_and_its_third_derivative_is_continuous_at_knots(degree) -> None:
    traj = _spline(degree)
    np.testing.assert_allclose(traj.evaluate(traj.times)[0], traj.points, atol=1e-12)
    eps = 1e-9
    for knot in traj.times[1:-1]:
        left, right = traj(knot - eps)[3], traj(knot + eps)[3]
        assert np.max(np.abs(right - left)) <= 1e-4, f"jerk jump at knot {knot}: {right - left}"
    for end in (traj.times[0], traj.times[-1]):
        _, v, a, _ = traj(end)
        assert np.max(np.abs(v)) <= 1e-10 and np.max(np.abs(a)) <= 1e-9, (v, a)


def test_degree_7_spline_jerk_is_continuous_into_the_hold() -> None:
    traj = _spline(7)
    for end in (traj.times[0], traj.times[-1]):
        inside = traj(end)[3]
        assert np.max(np.abs(inside)) <= 1e-9, f"jerk at end {end}: {inside}"
    q_after, *derivs = traj(10.0)
    np.testing.assert_allclose(q_after, traj.points[-1], atol=1e-12)
    assert not any(np.any(x) for x in derivs)


def test_spline_with_two_points_is_the_septic_rest_to_rest_motion() -> None:
    spline = SplineTrajectory([0.0, 2.0], [[0.0, 1.0], [1.0, -1.0]])
    p2p = PointToPoint([[0.0, 1.0], [1.0, -1.0]], durations=[2.0])
    t = np.linspace(-0.5, 2.5, 61)
    for a, b in zip(spline.evaluate(t), p2p.evaluate(t), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-10)


# --- CSV ------------------------------------------------------------------------------------


def _write(tmp_path: Path, text: str, name: str = "traj.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_reads_joint_names_and_samples(tmp_path: Path) -> None:
    path = _write(tmp_path, "t,shoulder,elbow\n# comment\n0,0,0\n1,0.5,1\n\n2,1,0\n")
    traj = SplineTrajectory.from_csv(path, n=2)
    assert traj.joint_names == ("shoulder", "elbow")
    np.testing.assert_allclose(traj(1.0)[0], [0.5, 1.0], atol=1e-12)
    assert traj.duration == 2.0


@pytest.mark.parametrize(
    ("text", "n", "needles"),
    [
        ("t,q1,q2\n0,0,0\n1,abc,1\n", 2, ["traj.csv:3", "column 2", "'abc'"]),
        ("t,q1,q2\n0,0,0\n", 2, ["at least 2", "got 1"]),
        ("t,q1\n0,0\n1,1\n1,2\n", 1, ["traj.csv:4", "strictly increasing"]),
        ("t,q1,q2\n0,0,0\n1,1,1\n", 3, ["traj.csv:1", "2 joint columns", "3 joints"]),
        ("t,q1,q2\n0,0,0\n1,1\n", 2, ["traj.csv:3", "2 columns", "header has 3"]),
        ("time_s,q1\n0,0\n1,1\n", 1, ["traj.csv:1", "'t'"]),
        ("t,q1\n0,0\n1,nan\n", 1, ["traj.csv:3", "not finite"]),
    ],
    ids=["non-numeric", "one-row", "not-increasing", "wrong-n", "ragged", "bad-header", "nan"],
)
def test_csv_errors_name_file_and_line(tmp_path: Path, text: str, n: int, needles) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        SplineTrajectory.from_csv(path, n=n)
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, message


def test_csv_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="not found.*nope.csv"):
        SplineTrajectory.from_csv(tmp_path / "nope.csv")


# --- config ---------------------------------------------------------------------------------


def test_config_sinusoid_broadcasts_scalars() -> None:
    cfg = {"type": "sinusoid", "offset": 0.1, "amplitude": [0.5, 1.0, 0.2], "frequency": 0.5}
    traj = trajectory_from_config(cfg, n=3)
    assert isinstance(traj, Sinusoid) and traj.n == 3
    np.testing.assert_array_equal(traj.offset, [0.1, 0.1, 0.1])
    np.testing.assert_array_equal(traj.phase, [0.0, 0.0, 0.0])


def test_config_point_to_point_and_csv_relative_to_base_dir(tmp_path: Path) -> None:
    cfg = {"type": "point_to_point", "waypoints": [[0, 0], [1, 2], 0.5], "durations": 1.5}
    traj = trajectory_from_config(cfg, n=2)
    assert isinstance(traj, PointToPoint)
    np.testing.assert_array_equal(traj.waypoints[2], [0.5, 0.5])
    np.testing.assert_array_equal(traj.durations, [1.5, 1.5])
    _write(tmp_path, "t,a,b\n0,0,0\n1,1,1\n")
    traj = trajectory_from_config({"type": "csv", "path": "traj.csv"}, n=2, base_dir=tmp_path)
    assert isinstance(traj, SplineTrajectory) and traj.joint_names == ("a", "b")


@pytest.mark.parametrize(
    ("cfg", "needle"),
    [
        ({"type": "helix"}, "trajectory.type"),
        ({"amplitude": 1, "frequency": 1}, "trajectory.type"),
        ({"type": "sinusoid", "amplitude": 1, "frequency": 1, "freq": 2}, "trajectory.freq"),
        ({"type": "sinusoid", "amplitude": [1, 2, 3], "frequency": 1}, "trajectory.amplitude"),
        ({"type": "sinusoid", "amplitude": 1, "frequency": float("nan")}, "trajectory.frequency"),
        ({"type": "sinusoid", "amplitude": 1, "frequency": -1}, "trajectory.frequency"),
        ({"type": "sinusoid", "frequency": 1}, "trajectory.amplitude"),
        ({"type": "sinusoid", "amplitude": "big", "frequency": 1}, "trajectory.amplitude"),
        (
            {"type": "point_to_point", "waypoints": [[0, 0], [1]], "durations": 1},
            "trajectory.waypoints[1]",
        ),
        ({"type": "point_to_point", "waypoints": [[0, 0]], "durations": 1}, "trajectory.waypoints"),
        (
            {"type": "point_to_point", "waypoints": [0, 1, 2], "durations": [1, 0]},
            "trajectory.durations",
        ),
        (
            {"type": "point_to_point", "waypoints": [0, 1], "durations": [1, 2]},
            "trajectory.durations",
        ),
        ({"type": "csv"}, "trajectory.path"),
        ({"type": "csv", "path": "x.csv", "degree": 3}, "trajectory.degree"),
    ],
)
def test_config_errors_name_the_key(cfg, needle: str) -> None:
    with pytest.raises(ConfigError) as info:
        trajectory_from_config(cfg, n=2)
    assert needle in str(info.value), str(info.value)


# --- limits ---------------------------------------------------------------------------------


def test_limits_pass_inside_and_ignore_infinite_bounds() -> None:
    traj = Sinusoid(offset=[0.0, 5.0], amplitude=[1.0, 100.0], frequency=1.0)
    check_within_limits(traj, [-1.01, -np.inf], [1.01, np.inf], t_end=2.0)


def test_limits_violation_names_joint_index_time_and_value() -> None:
    traj = Sinusoid(offset=[0.0, 0.0], amplitude=[0.1, 1.0], frequency=1.0)
    with pytest.raises(ConfigError) as info:
        check_within_limits(traj, [-1.0, -2.0], [1.0, 0.5], t_end=1.0, samples=1001)
    message = str(info.value)
    # sin(2πt) first exceeds 0.5 just after t = 1/12 s.
    assert "joint index 1" in message and "upper limit 0.5" in message, message
    t_reported = float(message.split("t = ")[1].split(" s")[0])
    assert 1 / 12 < t_reported < 1 / 12 + 2e-3, message


def _fourier():
    from rledctl.model.trajectory import FourierSeries

    return FourierSeries(0.4, [0.1, -0.2], [[0.3, -0.1], [0.2, 0.05]], [[0.0, 0.1], [-0.2, 0.1]])


@pytest.mark.parametrize(
    "make", [_sinusoid, _point_to_point, _spline, _fourier], ids=lambda f: f.__name__
)
def test_evaluate_into_writes_evaluates_bits_into_a_chunks_column_views(make) -> None:
    # evaluate_into writes each derivative into the (N, n) column view of a wider row-major
    # array (a compiled chunk's r rows): the bytes must be evaluate's, not merely close
    traj = make()
    n = traj.n
    t = np.arange(-300, 900) * 3.7e-3
    R = np.full((t.size, 5 * n + 1), np.nan)
    traj.evaluate_into(t, [R[:, 1 + i * n : 1 + (i + 1) * n] for i in range(4)])
    for i, want in enumerate(traj.evaluate(t)):
        got = np.ascontiguousarray(R[:, 1 + i * n : 1 + (i + 1) * n])
        bad = np.flatnonzero(got.view(np.int64) != want.view(np.int64))
        assert bad.size == 0, (
            f"derivative {i}: {bad.size} elements differ in their bits, first at {bad[0]}: "
            f"{got.ravel()[bad[0]]!r} vs {want.ravel()[bad[0]]!r}"
        )
    assert np.isnan(R[:, 0]).all() and np.isnan(R[:, 1 + 4 * n :]).all()  # nothing else


def test_sinusoid_is_its_closed_form_in_scalar_libm_arithmetic_bit_for_bit() -> None:
    # the independent oracle: Python floats and math.sin / math.cos (libm), one element at a
    # time, with the coefficients ω = 2πf, Aω, −Aω², −Aω³ the trajectory states
    traj = Sinusoid([0.1, -0.3, 2.0], [0.5, 0.8, -1e-3], [1.0, 0.4, 7.5], [0.0, 1.0, -2.5])
    omega, phase, offset, a, a1, a2, a3 = (v.tolist() for v in traj.coefficients())
    assert omega == [2.0 * math.pi * f for f in (1.0, 0.4, 7.5)]
    assert a2 == [-x * w * w for x, w in zip(a, omega, strict=True)]
    t = np.concatenate([np.arange(0, 5000) * 1e-4, [-0.0, 123.456, -987.5, 1e5]])
    q, v, acc, jerk = traj.evaluate(t)
    for k, tk in enumerate(t.tolist()):
        for i in range(3):
            arg = omega[i] * tk + phase[i]
            s, c = math.sin(arg), math.cos(arg)
            want = (offset[i] + a[i] * s, a1[i] * c, a2[i] * s, a3[i] * c)
            got = (q[k, i], v[k, i], acc[k, i], jerk[k, i])
            assert [x.hex() for x in want] == [float(x).hex() for x in got], (k, i, want, got)
