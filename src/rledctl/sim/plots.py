"""Figures of a :class:`~rledctl.sim.results.SimResult`, written as PNG files.

Figures are built as ``matplotlib.figure.Figure`` objects on an Agg canvas, so nothing
touches pyplot's global state or needs a display; each figure is cleared after saving.
:func:`plot_tracking_error` draws the paper's Fig. 1 / Fig. 2 (q̃_j(t) [rad] against t [s]);
:func:`write_figures` writes those for every joint plus positions, currents, voltages,
α̂ and δ̂. Per-joint figures stack one subplot per joint (readable up to n = 7).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from rledctl.sim.results import SimResult

__all__ = ["plot_tracking_error", "write_figures", "MAX_PARAMS_WITH_BOUNDS"]

#: Up to this many α̂ entries, the bounds of Π are drawn dashed next to each trace.
MAX_PARAMS_WITH_BOUNDS = 30

_DPI = 120


def plot_tracking_error(result: SimResult, joint: int, path: str | Path) -> Path:
    """Plot q̃_j(t) = q_j − q_d,j [rad] against t [s] and save it to ``path`` (PNG).

    ``joint`` is the 0-based joint index; the title uses the paper's 1-based numbering,
    "Tracking error of joint {joint + 1}" (joint 0 gives the paper's Fig. 1).
    """
    if not 0 <= joint < result.n:
        raise IndexError(f"joint index {joint} out of range for n = {result.n}")
    fig = _figure(6.4, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(result.t, result.q_tilde[:, joint], lw=1.0)
    ax.axhline(0.0, color="0.6", lw=0.6)
    _mark_divergence(ax, result)
    ax.set_title(f"Tracking error of joint {joint + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(rf"$\tilde{{q}}_{{{joint + 1}}}$ ({result.joint_names[joint]}) [rad]")
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def write_figures(result: SimResult, out_dir: str | Path) -> list[Path]:
    """Write all figures of ``result`` into ``out_dir`` (created); return their paths.

    ``fig{j}_tracking_error_joint{j}.png`` for j = 1 … n, ``positions.png`` (q_d and q),
    ``currents.png`` (I_d and I), ``voltages.png`` (u), ``alpha_hat.png`` (only if p > 0)
    and ``delta_hat.png`` (only if the controller has δ̂).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        plot_tracking_error(result, j, out / f"fig{j + 1}_tracking_error_joint{j + 1}.png")
        for j in range(result.n)
    ]
    paths.append(
        _per_joint_figure(
            result,
            [(result.q_des, "q_d", "--"), (result.q, "q", "-")],
            "Desired and actual joint positions",
            "rad",
            out / "positions.png",
        )
    )
    paths.append(
        _per_joint_figure(
            result,
            [(result.I_des, "I_d", "--"), (result.I, "I", "-")],
            "Desired and actual armature currents",
            "A",
            out / "currents.png",
        )
    )
    paths.append(
        _per_joint_figure(result, [(result.u, "u", "-")], "Voltages", "V", out / "voltages.png")
    )
    if result.p > 0:
        paths.append(_alpha_figure(result, out / "alpha_hat.png"))
    if result.delta_hat.shape[1] > 0:
        paths.append(_delta_figure(result, out / "delta_hat.png"))
    return paths


# --- helpers -------------------------------------------------------------------------------


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI)
    fig.clear()
    return path


def _mark_divergence(ax, result: SimResult) -> None:
    div = result.info.get("divergence")
    if isinstance(div, dict) and div.get("t") is not None:
        ax.axvline(float(div["t"]), color="tab:red", ls=":", lw=1.0, label="diverged")


def _per_joint_figure(
    result: SimResult,
    series: Sequence[tuple[NDArray, str, str]],
    title: str,
    unit: str,
    path: Path,
) -> Path:
    """One subplot per joint (stacked, shared t axis), each with every (data, label, ls)."""
    n = result.n
    fig = _figure(7.0, 1.2 + 1.5 * n)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        for data, label, ls in series:
            ax.plot(result.t, data[:, j], ls=ls, lw=1.0, label=label)
        _mark_divergence(ax, result)
        ax.set_ylabel(f"{result.joint_names[j]} [{unit}]")
        ax.grid(True, alpha=0.3)
    if len(series) > 1:
        axes[0].legend(loc="upper right", fontsize="small", ncol=len(series))
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    return _save(fig, path)


def _alpha_figure(result: SimResult, path: Path) -> Path:
    """α̂(t) traces; with ≤ MAX_PARAMS_WITH_BOUNDS entries and Π known, its bounds dashed.

    When every bound of Π is finite a second panel shows (α̂ − θ_min)/(θ_max − θ_min), so
    parameters of very different scale can all be seen inside [0, 1].
    """
    p = result.p
    lo, hi = result.theta_min, result.theta_max
    known = lo.size == p and hi.size == p
    with_bounds = known and p <= MAX_PARAMS_WITH_BOUNDS
    normalised = known and bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)))
    fig = _figure(7.0, 7.5 if normalised else 4.5)
    axes = fig.subplots(2 if normalised else 1, 1, sharex=True, squeeze=False)[:, 0]
    ax = axes[0]
    colors = [f"C{i % 10}" for i in range(p)]
    lw = 1.0 if p <= MAX_PARAMS_WITH_BOUNDS else 0.6
    for i in range(p):
        ax.plot(result.t, result.alpha_hat[:, i], color=colors[i], lw=lw)
        if with_bounds:
            for bound in (lo[i], hi[i]):
                if np.isfinite(bound):
                    ax.axhline(bound, color=colors[i], ls="--", lw=0.7, alpha=0.7)
    ax.set_title(
        rf"Parameter estimates $\hat{{\alpha}}$ ({p} entries)"
        + (r", bounds of $\Pi$ dashed" if with_bounds else "")
    )
    ax.set_ylabel(r"$\hat{\alpha}$ [SI]")
    if normalised:
        width = np.where(hi > lo, hi - lo, 1.0)
        scaled = (result.alpha_hat - lo) / width
        for i in range(p):
            axes[1].plot(result.t, scaled[:, i], color=colors[i], lw=lw)
        for bound in (0.0, 1.0):
            axes[1].axhline(bound, color="k", ls="--", lw=0.8)
        axes[1].set_ylabel(r"$(\hat{\alpha}-\theta_{min})/(\theta_{max}-\theta_{min})$")
    for a in axes:
        _mark_divergence(a, result)
        a.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    return _save(fig, path)


def _delta_figure(result: SimResult, path: Path) -> Path:
    """δ̂(t) entries stacked, one subplot each."""
    k = result.delta_hat.shape[1]
    fig = _figure(7.0, 1.2 + 1.5 * k)
    axes = fig.subplots(k, 1, sharex=True, squeeze=False)[:, 0]
    for i, ax in enumerate(axes):
        ax.plot(result.t, result.delta_hat[:, i], lw=1.0)
        ax.set_ylabel(rf"$\hat{{\delta}}_{{{i + 1}}}$")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(r"Robust gain estimates $\hat{\delta}$ (eq. (20))")
    return _save(fig, path)
