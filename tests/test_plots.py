"""The figures draw the data where it is: traces read back from the PNG pixels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from rledctl.sim.plots import plot_tracking_error, write_figures
from rledctl.sim.results import SimResult

FRAME = (51, 51, 51)  # the panels' outline (#333333)


def _result(t: np.ndarray, q_tilde: np.ndarray, u: np.ndarray | None = None, **info) -> SimResult:
    N, n = q_tilde.shape
    q_des = np.zeros((N, n))
    return SimResult(
        t=t,
        q=q_des + q_tilde,
        q_des=q_des,
        I=np.zeros((N, n)),
        I_des=np.zeros((N, n)),
        u=np.zeros((N, n)) if u is None else u,
        alpha_hat=np.zeros((N, 0)),
        delta_hat=None,
        joint_names=tuple(f"j{k + 1}" for k in range(n)),
        info={"status": "ok", "divergence": None, **info},
    )


def _panels(path: Path) -> tuple[np.ndarray, list[tuple[int, int, int, int]]]:
    """The image (H, W, 3) and each panel's frame (x0, y0, x1, y1), found from the outline."""
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    dark = np.all(img == FRAME, axis=2)
    rows = np.flatnonzero(dark.sum(axis=1) > 0.5 * img.shape[1])
    cols = np.flatnonzero(dark.sum(axis=0) > 0.3 * img.shape[0] / max(1, rows.size // 2))
    x0, x1 = int(cols.min()), int(cols.max())
    assert rows.size % 2 == 0, rows
    return img, [(x0, int(a), x1, int(b)) for a, b in zip(rows[::2], rows[1::2], strict=True)]


def _blue(img: np.ndarray) -> np.ndarray:
    """Pixels of the first palette colour (#1f77b4) and its antialiased edges."""
    r, b = img[..., 0], img[..., 2]
    return (b - r > 60) & (b > 120)


def test_a_ramp_is_drawn_on_the_line_its_limits_give(tmp_path: Path) -> None:
    """q̃ from 0 to 1 rad: limits padded by 5 % of the span, so its first and last columns
    sit 0.05/1.1 of the panel height inside the frame, and every column between on the line."""
    t = np.linspace(0.0, 2.0, 5001)
    path = plot_tracking_error(_result(t, (t / 2.0)[:, None]), 0, tmp_path / "ramp.png")
    img, [(x0, y0, x1, y1)] = _panels(path)
    blue = _blue(img)
    h = y1 - y0
    xs = np.arange(x0 + 3, x1 - 2)
    edges = [np.flatnonzero(blue[y0 + 1 : y1, x])[[0, -1]] for x in xs]
    mean_rows = np.array([e.mean() for e in edges]) + y0 + 1
    expected = y1 - h * (0.05 + (xs - x0) / (x1 - x0)) / 1.1
    assert np.max(np.abs(mean_rows - expected)) < 1.5, np.max(np.abs(mean_rows - expected))


def test_chattering_keeps_its_envelope_in_every_pixel_column(tmp_path: Path) -> None:
    """u alternating ±1 V every sample over 10⁵ samples (far more than the panel's pixels):
    every column of the voltage panel reaches both +1 and −1 (a decimation that kept every
    k-th sample would draw one flat line)."""
    N = 100_000
    t = np.linspace(0.0, 10.0, N)
    u = np.where(np.arange(N) % 2 == 0, 1.0, -1.0)[:, None]
    paths = write_figures(_result(t, np.zeros((N, 1)), u=u), tmp_path / "figs")
    img, [(x0, y0, x1, y1)] = _panels(next(p for p in paths if p.name == "voltages.png"))
    blue = _blue(img)
    h = y1 - y0
    top, bottom = y0 + h * 0.05 / 1.1, y1 - h * 0.05 / 1.1  # +1 V and −1 V
    for x in range(x0 + 3, x1 - 2):
        rows = np.flatnonzero(blue[y0 + 1 : y1, x]) + y0 + 1
        assert rows.size and rows.min() <= top + 2 and rows.max() >= bottom - 2, (x, rows)


def test_an_arm_of_more_than_two_joints_gets_one_tracking_error_figure(tmp_path: Path) -> None:
    """n = 3: tracking_error.png with three panels, each trace at its own constant q̃."""
    t = np.linspace(0.0, 1.0, 201)
    q_tilde = np.tile([0.1, -0.2, 0.3], (t.size, 1))
    paths = write_figures(_result(t, q_tilde), tmp_path / "figs")
    assert [p.name for p in paths] == [
        "tracking_error.png",
        "positions.png",
        "currents.png",
        "voltages.png",
    ]
    img, panels = _panels(paths[0])
    assert len(panels) == 3
    blue = _blue(img)
    for (x0, y0, x1, y1), value in zip(panels, (0.1, -0.2, 0.3), strict=True):
        lo, hi = min(0.0, value), max(0.0, value)  # the zero line is part of the limits
        pad = 0.05 * (hi - lo)
        row = y1 - (value - (lo - pad)) / (hi - lo + 2 * pad) * (y1 - y0)
        rows = np.flatnonzero(blue[y0 + 1 : y1, (x0 + x1) // 2]) + y0 + 1
        assert rows.size and abs(rows.mean() - row) < 1.5, (value, rows, row)


def test_a_diverged_run_with_non_finite_samples_is_drawn(tmp_path: Path) -> None:
    """NaN and inf samples break the line; the finite ones set the limits."""
    t = np.linspace(0.0, 1.0, 101)
    q_tilde = np.sin(t)[:, None].copy()
    q_tilde[60], q_tilde[80:] = np.nan, np.inf
    result = _result(t, q_tilde, divergence={"t": 0.8, "cause": "inf"})
    path = plot_tracking_error(result, 0, tmp_path / "div.png")
    img, [(x0, y0, x1, y1)] = _panels(path)
    blue = _blue(img)
    x_div = x0 + 0.8 * (x1 - x0)
    assert blue[y0:y1, x0 + 3 : int(x_div) - 2].any(axis=0).mean() > 0.95  # drawn before
    assert not blue[y0:y1, int(x_div) + 3 : x1 - 2].any()  # nothing after the divergence
    red = (img[..., 0] > 180) & (img[..., 1] < 90)
    assert red[y0:y1, int(x_div) - 1 : int(x_div) + 2].any()  # the divergence marked


def test_a_result_of_no_or_one_sample_still_gets_its_figures(tmp_path: Path) -> None:
    """An interrupted run at t = 0 (--partial-figures) logs zero or one sample: every figure
    is written, frames without traces."""
    for N in (0, 1):
        t = np.zeros(N)
        paths = write_figures(_result(t, np.zeros((N, 3))), tmp_path / f"n{N}")
        assert [p.name for p in paths][0] == "tracking_error.png" and len(paths) == 4
        img, panels = _panels(paths[0])
        assert len(panels) == 3
        assert N == 1 or not _blue(img).any()  # nothing to draw


def test_the_figures_drawn_on_threads_are_the_ones_drawn_one_after_another(
    tmp_path: Path, monkeypatch
) -> None:
    """write_figures draws on FIGURE_THREADS threads: the same files, byte for byte, in the
    same order as on one thread (each figure its own image; nothing shared but fonts)."""
    from rledctl.sim import plots

    t = np.linspace(0.0, 1.0, 2001)
    rng = np.random.default_rng(3)
    q_tilde = np.cumsum(rng.normal(size=(t.size, 3)), axis=0) * 1e-3
    u = np.sin(40 * t)[:, None] * np.array([3.0, -2.0, 1.0])
    result = _result(t, q_tilde, u=u)
    monkeypatch.setattr(plots, "FIGURE_THREADS", 1)
    one = write_figures(result, tmp_path / "one")
    monkeypatch.setattr(plots, "FIGURE_THREADS", 2)
    two = write_figures(result, tmp_path / "two")
    assert [p.name for p in one] == [p.name for p in two] and len(one) == 4
    for a, b in zip(one, two, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def test_a_figure_that_fails_stops_the_others_and_nothing_more_is_written(
    tmp_path: Path, monkeypatch
) -> None:
    """On threads, an error (or Ctrl-C) in one figure reaches the caller at once, without
    waiting for a figure being drawn on the other thread — which then writes nothing."""
    import threading

    from rledctl.sim import plots

    monkeypatch.setattr(plots, "FIGURE_THREADS", 2)

    t = np.linspace(0.0, 1.0, 101)
    result = _result(t, np.zeros((t.size, 1)))
    go, done = threading.Event(), threading.Event()

    def slow():
        go.wait(10)
        try:
            return plot_tracking_error(result, 0, tmp_path / "slow.png")
        finally:
            done.set()

    def fails():
        raise KeyboardInterrupt

    jobs = [(slow, ()), (fails, ()), (plot_tracking_error, (result, 0, tmp_path / "late.png"))]
    raised = False
    try:
        plots._draw_all(jobs)
    except KeyboardInterrupt:
        raised = True
    assert raised and not done.is_set()  # the caller did not wait for the slow figure
    go.set()
    assert done.wait(10)
    assert not (tmp_path / "slow.png").exists() and not (tmp_path / "late.png").exists()


def test_the_background_and_the_reference_keep_their_exact_colours(tmp_path: Path) -> None:
    """The PNG's palette holds every colour drawn: a panel's background is pure white and the
    reference q_d (3 px wide, grey #a0a0a0) keeps its exact grey along its rows (an adaptive
    palette of 128 clusters had moved white to its cluster's mean: no pixel was white)."""
    t = np.linspace(0.0, 1.0, 1001)
    paths = write_figures(_result(t, np.ones((t.size, 1))), tmp_path / "figs")
    img, [(x0, y0, x1, y1)] = _panels(next(p for p in paths if p.name == "positions.png"))
    inside = img[y0 + 2 : y1 - 1, x0 + 2 : x1 - 1]
    white = np.all(inside == 255, axis=2)
    assert white.mean() > 0.8, white.mean()
    h = y1 - y0
    row = round(y1 - h * 0.05 / 1.1)  # q_d = 0 in limits [−0.05, 1.05]
    grey = np.all(img[row - 3 : row + 4, x0 + 2 : x1 - 1] == (160, 160, 160), axis=2)
    full = grey.mean(axis=1)  # per row: the share of the panel's columns exactly #a0a0a0
    assert np.sort(full)[-2:].min() > 0.95, full  # two rows (of six sub-pixel rows) covered


def test_the_bounds_of_pi_are_dashed_four_pixels_on_four_off(tmp_path: Path) -> None:
    """p = 2 with finite bounds: each bound is a dashed line in its parameter's colour, runs
    of 4–5 px drawn and 3–4 px left, all along the panel (a solid line is one run)."""
    t = np.linspace(0.0, 1.0, 201)
    N = t.size
    result = SimResult(
        t=t,
        q=np.zeros((N, 1)),
        q_des=np.zeros((N, 1)),
        I=np.zeros((N, 1)),
        I_des=np.zeros((N, 1)),
        u=np.zeros((N, 1)),
        alpha_hat=np.tile([0.2, 0.5], (N, 1)),
        delta_hat=None,
        theta_min=np.array([0.0, -1.0]),
        theta_max=np.array([1.0, 2.0]),
        joint_names=("j1",),
        info={"status": "ok", "divergence": None},
    )
    path = next(p for p in write_figures(result, tmp_path / "figs") if p.name == "alpha_hat.png")
    img, panels = _panels(path)
    x0, y0, x1, y1 = panels[0]
    row = y1 - (1.0 - (-1.15)) / 3.3 * (y1 - y0)  # θ_max,1 = 1 in limits [−1.15, 2.15]
    blue = _blue(img)
    best = max(range(round(row) - 2, round(row) + 3), key=lambda r: blue[r, x0:x1].sum())
    line = blue[best, x0 + 1 : x1 - 4].astype(np.int8)
    edges = np.flatnonzero(np.diff(np.r_[0, line, 0]))
    on, off = edges[1::2] - edges[::2], edges[2::2] - edges[1:-1:2]
    assert on.size > 0.9 * (x1 - x0) / 8, on.size  # a dash every 8 px
    assert on.min() >= 3 and on.max() <= 6, on
    assert off.min() >= 2 and off.max() <= 5, off


def test_a_figure_drawn_after_another_is_the_one_drawn_alone(tmp_path: Path) -> None:
    """write_figures draws each figure on the layer of the one before (cleared, grown to the
    largest): Fig. 2 after Fig. 1, and after a taller figure of chattering voltages, is byte
    for byte plot_tracking_error's own on a fresh layer."""
    from rledctl.sim import plots

    t = np.linspace(0.0, 1.0, 1001)
    q_tilde = np.column_stack([np.sin(9 * t), 0.3 * np.cos(5 * t)])
    u = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)[:, None] * np.array([1.0, 2.0])
    result = _result(t, q_tilde, u=u)
    paths = write_figures(result, tmp_path / "figs")
    assert [p.name for p in paths[:2]] == [
        "fig1_tracking_error_joint1.png",
        "fig2_tracking_error_joint2.png",
    ]
    alone = plot_tracking_error(result, 1, tmp_path / "alone.png").read_bytes()
    assert paths[1].read_bytes() == alone
    voltages = (result, [(result.u, None, "u")], "Voltages", "V", tmp_path / "v.png")
    after = (result, 1, tmp_path / "after.png")
    plots._draw_all([(plots._per_joint_figure, voltages), (plot_tracking_error, after)])
    assert (tmp_path / "after.png").read_bytes() == alone
