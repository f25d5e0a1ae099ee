"""Figures of a :class:`~rledctl.sim.results.SimResult`, written as PNG files.

The figures are time series on stacked panels that share the t axis, drawn straight into an
image with Pillow: a figure costs a few milliseconds, where matplotlib's import alone took
longer than the rest of a short ``rledctl simulate`` (issue 32: the eleven matplotlib figures
of a warm 1 s UR5 run were 65–70 % of the command). Each trace is decimated to its panel's
pixel columns first (the minimum and the maximum of the samples each column covers, so a
chattering voltage keeps its envelope), the lines are drawn at twice the resolution over the
panels and reduced (antialiasing; the thin ones with a square pen, a tenth of the time of
Pillow's wide line), the text uses the DejaVu Sans that matplotlib ships, each label rendered
once, and the PNG is a palette image of one fixed palette (the colours drawn and their
antialiased blends: mapped in a tenth of an adaptive quantisation's time, every drawn colour
exact).

:func:`plot_tracking_error` draws the paper's Fig. 1 / Fig. 2 (q̃_j(t) [rad] against t [s]);
:func:`write_figures` writes one figure per concept: the tracking errors, positions,
currents, voltages, α̂ and δ̂. :func:`warm_up` pays the first figure's one-off cost (Pillow's
import, the fonts) ahead, e.g. on a thread while a run simulates.
"""

from __future__ import annotations

import importlib.util
import math
import os
import threading
import zlib
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rledctl.cache import LRUCache, memo_table
from rledctl.sim.results import SimResult

__all__ = ["MAX_PARAMS_WITH_BOUNDS", "plot_tracking_error", "warm_up", "write_figures"]

#: Up to this many α̂ entries, the bounds of Π are drawn dashed next to each trace.
MAX_PARAMS_WITH_BOUNDS = 30

#: Up to this many joints, the tracking errors are one figure per joint, as the paper's
#: Fig. 1 and Fig. 2; beyond, one figure with a panel per joint.
PER_JOINT_TRACKING_FIGURES = 2

#: The colours of the traces (matplotlib's tab10).
PALETTE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)

_WIDTH = 800  # px, every figure
_LEFT, _RIGHT, _TOP, _BOTTOM, _GAP = 86, 16, 36, 44, 12  # px margins and gap between panels
_SUPER = 2  # lines drawn at _SUPER × the resolution, then reduced (antialiasing)
_LAYER_MARGIN = 4  # px: the supersampled layer covers the panels and this much around them
_FONT_SIZES = (12, 13, 15)  # px: tick labels and legends, axis labels, the title
_PEN = 3  # px of the supersampled layer: lines up to this wide are drawn with a square pen
_REFERENCE = "#a0a0a0"  # desired signals: wide and grey under the actual one
_PNG_COMPRESSION = 1  # zlib level 1, run-length matches (Z_RLE): a palette image's rows of white
_TEXT = ("#000000", "#333333", "#999999", "#cccccc", "#ebebeb", _REFERENCE)  # frames, text, grid

#: The threads :func:`write_figures` draws its figures on (at most the CPUs). One: what a
#: second thread could overlap (the reduction, palette and PNG, Pillow's GIL-free part) is
#: now a third of a figure, and each text label's paste hands the GIL back and forth; on
#: this 2-core machine two threads cost ~30 % more CPU for no shorter wall time (issue 32).
FIGURE_THREADS = 1


def _png_palette(separation: float = 10.0) -> tuple[int, ...]:
    """The one palette of every figure, flat (r, g, b, …): white, black, every colour drawn,
    each blended with white at the ¼, ½ and ¾ coverage a 2×2 reduction gives, the actual
    trace's C0 over the reference and the grid, and a grey ramp (the text's antialiasing).
    An entry nearer than ``separation`` (RGB distance) to an earlier one is left out, so
    Pillow's nearest-colour mapping (a cache of 4×4×2 RGB boxes) returns every entry as
    itself: a pixel of a drawn colour keeps its exact value."""

    def rgb(c: str) -> tuple[int, int, int]:
        return int(c[1:3], 16), int(c[3:5], 16), int(c[5:7], 16)

    def mix(a, b, w: float) -> tuple[int, ...]:
        return tuple(round(w * x + (1 - w) * y) for x, y in zip(a, b, strict=True))

    white = (255, 255, 255)
    colours = [rgb(c) for c in (*PALETTE, *_TEXT)]
    candidates = [white, *colours]
    candidates += [mix(c, white, w) for c in colours for w in (0.75, 0.5, 0.25)]
    for under in (_REFERENCE, "#ebebeb"):
        candidates += [mix(rgb(PALETTE[0]), rgb(under), w) for w in (0.75, 0.5, 0.25)]
    candidates += [(g, g, g) for g in range(0, 256, 8)]
    palette: list[tuple[int, ...]] = []
    for c in candidates:
        if all(math.dist(c, e) >= separation for e in palette):
            palette.append(c)
    return tuple(v for c in palette for v in c)


#: The palette of every figure's PNG (:func:`_png_palette`): a fixed palette maps the image in
#: a tenth of the time of an adaptive quantisation, and keeps every drawn colour exact.
_PNG_PALETTE = _png_palette()

_STOP = threading.local()  # a drawing thread's stop flag (set on an interrupt): nothing saved
_LAYER = threading.local()  # while write_figures draws: each thread's layer, for its next figure


def _layer(size: tuple[int, int]):
    """A white RGB image of at least ``size`` [px], white over ``size``: while
    :func:`write_figures` draws (``_LAYER.reuse``), the thread's layer of its figure before,
    cleared (fresh pages cost the first two figures of a run ~10 ms each), grown to the
    largest figure so far; otherwise a new one."""
    from PIL import Image

    kept = getattr(_LAYER, "image", None)
    if kept is not None and kept.size[0] >= size[0] and kept.size[1] >= size[1]:
        kept.paste("white", (0, 0, *size))
        return kept
    if not getattr(_LAYER, "reuse", False):
        return Image.new("RGB", size, "white")
    if kept is not None:
        size = (max(size[0], kept.size[0]), max(size[1], kept.size[1]))
    _LAYER.image = Image.new("RGB", size, "white")
    return _LAYER.image


def plot_tracking_error(result: SimResult, joint: int, path: str | Path) -> Path:
    """Plot q̃_j(t) = q_j − q_d,j [rad] against t [s] and save it to ``path`` (PNG).

    ``joint`` is the 0-based joint index; the title uses the paper's 1-based numbering,
    "Tracking error of joint {joint + 1}" (joint 0 gives the paper's Fig. 1).
    """
    if not 0 <= joint < result.n:
        raise IndexError(f"joint index {joint} out of range for n = {result.n}")
    fig = _Figure(f"Tracking error of joint {joint + 1}", result.t, [260], _divergence(result))
    fig.panel(
        0,
        f"q̃{_subscript(joint + 1)} ({result.joint_names[joint]}) [rad]",
        [_Trace(result.q_tilde[:, joint], PALETTE[0], 1.2)],
        hlines=[_HLine(0.0, "#999999")],
    )
    return fig.save(path)


def write_figures(result: SimResult, out_dir: str | Path) -> list[Path]:
    """Write the figures of ``result`` into ``out_dir`` (created); return their paths.

    The tracking errors: ``fig{j}_tracking_error_joint{j}.png`` for j = 1 … n when n ≤
    :data:`PER_JOINT_TRACKING_FIGURES` (the paper's Fig. 1 and Fig. 2), else
    ``tracking_error.png`` with one panel per joint; then ``positions.png`` (q_d and q),
    ``currents.png`` (I_d and I), ``voltages.png`` (u), ``alpha_hat.png`` (only if p > 0)
    and ``delta_hat.png`` (only if the controller has δ̂).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[Callable[..., Path], tuple]] = []
    if result.n <= PER_JOINT_TRACKING_FIGURES:
        for j in range(result.n):
            name = f"fig{j + 1}_tracking_error_joint{j + 1}.png"
            jobs.append((plot_tracking_error, (result, j, out / name)))
    else:
        tracking = [(result.q_tilde, None, "q̃")]
        jobs.append(
            (
                _per_joint_figure,
                (
                    result,
                    tracking,
                    "Tracking errors q̃ = q − q_d",
                    "rad",
                    out / "tracking_error.png",
                    True,
                ),
            )
        )
    positions = [(result.q_des, _REFERENCE, "q_d"), (result.q, None, "q")]
    currents = [(result.I_des, _REFERENCE, "I_d"), (result.I, None, "I")]
    jobs += [
        (
            _per_joint_figure,
            (result, positions, "Desired and actual joint positions", "rad", out / "positions.png"),
        ),
        (
            _per_joint_figure,
            (result, currents, "Desired and actual armature currents", "A", out / "currents.png"),
        ),
        (
            _per_joint_figure,
            (result, [(result.u, None, "u")], "Voltages", "V", out / "voltages.png"),
        ),
    ]
    if result.p > 0:
        jobs.append((_alpha_figure, (result, out / "alpha_hat.png")))
    if result.delta_hat.shape[1] > 0:
        jobs.append((_delta_figure, (result, out / "delta_hat.png")))
    return _draw_all(jobs)


def warm_up() -> None:
    """Import what drawing a figure needs (Pillow's image, drawing, font, palette and PNG
    modules) and open the fonts: the first figure's one-off cost (~30 ms), which a caller can
    pay while something else runs. ``rledctl simulate`` does it on a thread while the
    compiled loop runs (a foreign call: the GIL released). Nothing is drawn or written."""
    from PIL import Image, ImageDraw, PngImagePlugin  # noqa: F401  (ImageDraw: its fonts)

    Image.new("P", (1, 1)).putpalette(_PNG_PALETTE)  # and ImagePalette
    for size in _FONT_SIZES:
        _font(size)


def _draw_all(jobs: list[tuple[Callable[..., Path], tuple]]) -> list[Path]:
    """Each ``fn(*args) → path`` of ``jobs``, the paths in ``jobs``' order: one after another
    in the calling thread (an interrupt lands between two of Pillow's calls, milliseconds),
    or with :data:`FIGURE_THREADS` > 1 on that many threads (Pillow reduces, quantises and
    encodes with the GIL released). There an interrupt (KeyboardInterrupt in the calling
    thread) does not wait: the figures not started are dropped and the ones being drawn
    write nothing (:class:`_Figure` checks the stop flag before it saves)."""
    workers = min(FIGURE_THREADS, len(jobs), os.cpu_count() or 1)
    if workers <= 1:
        _LAYER.reuse = True
        try:
            return [fn(*args) for fn, args in jobs]
        finally:
            _LAYER.reuse, _LAYER.image = False, None
    stop = threading.Event()

    def run(fn, args):
        _STOP.flag = stop
        _LAYER.reuse = True  # a worker's layer goes with its thread
        if stop.is_set():
            return None
        try:
            return fn(*args)
        except BaseException:
            stop.set()  # before this thread takes another figure
            raise

    pool = ThreadPoolExecutor(workers, thread_name_prefix="rledctl-figures")
    try:
        futures = [pool.submit(run, fn, args) for fn, args in jobs]
        wait(futures, return_when=FIRST_EXCEPTION)
        failed = [f for f in futures if f.done() and f.exception() is not None]
        if failed:
            raise failed[0].exception()
    except BaseException:
        stop.set()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return [f.result() for f in futures]


# --- the figures ------------------------------------------------------------------------------


def _per_joint_figure(
    result: SimResult,
    series: Sequence[tuple[NDArray, str | None, str]],
    title: str,
    unit: str,
    path: Path,
    zero: bool = False,
) -> Path:
    """One panel per joint (stacked, shared t axis), each with every (data, colour, label):
    a colour (the reference) is drawn wide under the others, None is the actual signal (C0)."""
    n = result.n
    fig = _Figure(title, result.t, [150 if n > 3 else 200] * n, _divergence(result))
    for j in range(n):
        traces = [
            _Trace(data[:, j], colour, 3.0) if colour else _Trace(data[:, j], PALETTE[0], 1.2)
            for data, colour, _ in series
        ]
        fig.panel(
            j,
            f"{result.joint_names[j]} [{unit}]",
            traces,
            hlines=[_HLine(0.0, "#999999")] if zero else [],
            legend=[(t.colour, label) for t, (_, _, label) in zip(traces, series, strict=True)]
            if j == 0 and len(series) > 1
            else [],
        )
    return fig.save(path)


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
    title = f"Parameter estimates α̂ ({p} entries)" + (", bounds of Π dashed" if with_bounds else "")
    fig = _Figure(title, result.t, [300, 300] if normalised else [360], _divergence(result))
    colours = [PALETTE[i % len(PALETTE)] for i in range(p)]
    lw = 1.0 if p <= MAX_PARAMS_WITH_BOUNDS else 0.6
    bounds = []
    if with_bounds:
        bounds = [
            _HLine(float(b), colours[i], dashed=True)
            for i in range(p)
            for b in (lo[i], hi[i])
            if np.isfinite(b)
        ]
    fig.panel(0, "α̂ [SI]", [_Trace(result.alpha_hat, colours, lw)], hlines=bounds)
    if normalised:
        width = np.where(hi > lo, hi - lo, 1.0)
        scaled = (result.alpha_hat - lo) / width
        fig.panel(
            1,
            "(α̂ − θ_min)/(θ_max − θ_min)",
            [_Trace(scaled, colours, lw)],
            hlines=[_HLine(0.0, "#000000", dashed=True), _HLine(1.0, "#000000", dashed=True)],
        )
    return fig.save(path)


def _delta_figure(result: SimResult, path: Path) -> Path:
    """δ̂(t) entries stacked, one panel each."""
    k = result.delta_hat.shape[1]
    fig = _Figure(
        "Robust gain estimates δ̂ (eq. (20))",
        result.t,
        [150 if k > 3 else 200] * k,
        _divergence(result),
    )
    for i in range(k):
        fig.panel(i, f"δ̂{_subscript(i + 1)}", [_Trace(result.delta_hat[:, i], PALETTE[0], 1.2)])
    return fig.save(path)


def _divergence(result: SimResult) -> float | None:
    div = result.info.get("divergence")
    if isinstance(div, dict) and div.get("t") is not None:
        return float(div["t"])
    return None


def _subscript(k: int) -> str:
    return str(k).translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉"))


# --- drawing ----------------------------------------------------------------------------------


@dataclass
class _Trace:
    """Samples y: (N,) or (N, k) (k traces) in the panel's unit; a colour (or one per
    trace) and a line width [px]."""

    y: NDArray
    colour: str | list[str]
    width: float


@dataclass
class _HLine:
    """A horizontal line at ``y`` (part of the panel's limits when finite)."""

    y: float
    colour: str
    dashed: bool = False


@dataclass
class _Figure:
    """A figure of stacked panels (``heights`` [px]) over the samples ``t`` [s]: the lines
    of every panel are drawn on one supersampled layer, the frames and text after the
    reduction. ``divergence``: the time [s] marked by a red dotted line in every panel."""

    title: str
    t: NDArray
    heights: list[int]
    divergence: float | None = None
    _panels: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        from PIL import ImageDraw

        self.t = np.asarray(self.t, dtype=float)
        self.size = (_WIDTH, _TOP + sum(self.heights) + _GAP * (len(self.heights) - 1) + _BOTTOM)
        # the layer covers the panels (and a line's width beyond), not the margins' text
        m = _LAYER_MARGIN
        self._origin = (_LEFT - m, _TOP - m)
        layer = (self.size[0] - _RIGHT + m - _LEFT + m, self.size[1] - _BOTTOM + m - _TOP + m)
        self._layer = (layer[0] * _SUPER, layer[1] * _SUPER)
        self._lines = _layer(self._layer)
        self._draw = ImageDraw.Draw(self._lines)
        t_ok = self.t[np.isfinite(self.t)]
        t0, t1 = (float(t_ok[0]), float(t_ok[-1])) if t_ok.size else (0.0, 1.0)
        self.xlim = (t0, t1) if t1 > t0 else (t0 - 0.5, t0 + 0.5)
        self.xticks = _ticks(*self.xlim, target=8)

    def _box(self, i: int) -> tuple[int, int, int, int]:
        y0 = _TOP + sum(self.heights[:i]) + _GAP * i
        return _LEFT, y0, self.size[0] - _RIGHT, y0 + self.heights[i]

    def _x(self, t: NDArray) -> NDArray:
        x0, _, x1, _ = self._box(0)
        return x0 + (t - self.xlim[0]) / (self.xlim[1] - self.xlim[0]) * (x1 - x0)

    def panel(
        self,
        i: int,
        ylabel: str,
        traces: Sequence[_Trace],
        hlines: Sequence[_HLine] = (),
        legend: Sequence[tuple[str, str]] = (),
    ) -> None:
        """Draw panel ``i``'s traces (decimated to its pixel columns) and lines."""
        x0, y0, x1, y1 = self._box(i)
        columns = x1 - x0
        data = [(tr, _decimate(self.t, _columns(tr.y, self.t.size), columns)) for tr in traces]
        ylim = _limits(
            [y for _, (_, y) in data] + [np.array([h.y]) for h in hlines if np.isfinite(h.y)]
        )
        yticks = _ticks(*ylim, target=max(4, (y1 - y0) // 35))
        self._panels[i] = (ylabel, ylim, yticks, hlines, legend)

        def to_y(v: NDArray) -> NDArray:
            z = y1 - (v - ylim[0]) / (ylim[1] - ylim[0]) * (y1 - y0)
            return np.clip(z, y0 - 2, y1 + 2)  # a line never leaves its panel

        s = _SUPER
        ox, oy = self._origin

        def on_layer(x, y):  # figure px → px of the supersampled layer
            return (x - ox) * s, (y - oy) * s

        for v in yticks:  # the grid, under the data
            self._draw.line([on_layer(x0, to_y(v)), on_layer(x1, to_y(v))], "#ebebeb", s)
        for v in self.xticks:
            xv = float(self._x(np.array(v)))
            self._draw.line([on_layer(xv, y0), on_layer(xv, y1)], "#ebebeb", s)
        for h in hlines:
            if np.isfinite(h.y):
                self._hline(float(to_y(np.array(h.y))), x0, x1, h.colour, h.dashed)
        for tr, (t, y) in data:
            xs = (self._x(t) - ox) * s
            colours = tr.colour if isinstance(tr.colour, list) else [tr.colour] * y.shape[1]
            width = max(1, round(tr.width * s))
            for k in range(y.shape[1]):
                self._polyline(xs, (to_y(y[:, k]) - oy) * s, colours[k], width)
        if self.divergence is not None and self.xlim[0] <= self.divergence <= self.xlim[1]:
            xd = float(self._x(np.array(self.divergence)))
            for yy in range(y0, y1, 6):
                dash = [on_layer(xd, yy), on_layer(xd, min(yy + 3, y1))]
                self._draw.line(dash, "#d62728", s)

    def _polyline(self, xs: NDArray, ys: NDArray, colour: str, width: int) -> None:
        """Lines through the finite points (a NaN or inf breaks the line), ``width`` [px of
        the supersampled layer]: up to :data:`_PEN` px, a square pen (the one-pixel line
        drawn at every offset of a width × width square: a tenth of the time of Pillow's wide
        line, which fills a polygon per segment), wider, Pillow's wide line."""
        ok = np.isfinite(ys)
        if ok.all():
            runs = [(0, ys.size)]
        else:
            edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
            runs = list(zip(edges[::2], edges[1::2], strict=True))
        xy = np.empty((ys.size, 2), dtype=np.float32)  # Pillow reads a float32 buffer as is
        xy[:, 0], xy[:, 1] = xs, ys
        pen = [k - (width - 1) / 2 for k in range(width)] if width <= _PEN else [0.0]
        for a, b in runs:
            if b - a == 1:
                self._draw.point(xy[a].tolist(), colour)
                continue
            if width > _PEN:
                self._draw.line(xy[a:b], colour, width)
                continue
            for dx in pen:
                for dy in pen:
                    self._draw.line(xy[a:b] + np.float32((dx, dy)), colour, 1)

    def _hline(self, y: float, x0: int, x1: int, colour: str, dashed: bool) -> None:
        """A horizontal line at ``y`` from ``x0`` to ``x1`` [px], 1 px wide; ``dashed``: 4 px
        on, 4 px off (one paste through a mask, not a line per dash)."""
        from PIL import Image

        s = _SUPER
        ox, oy = self._origin
        if not dashed:
            self._draw.line(
                [((x0 - ox) * s, (y - oy) * s), ((x1 - ox) * s, (y - oy) * s)], colour, s
            )
            return
        on = (np.arange((x1 - x0) * s + 1) % (8 * s) <= 4 * s).astype(np.uint8) * 255
        mask = Image.frombytes("L", (on.size, s), np.tile(on, s).tobytes())
        self._lines.paste(colour, ((x0 - ox) * s, round((y - oy) * s - s / 2)), mask)

    def save(self, path: str | Path) -> Path:
        """Reduce the lines, draw frames, ticks, labels, legends and the title; write the
        PNG to ``path``."""
        from PIL import Image, ImageDraw

        img = Image.new("RGB", self.size, "white")
        img.paste(self._lines.reduce(_SUPER, (0, 0, *self._layer)), self._origin)
        draw = ImageDraw.Draw(img)
        small, font, big = _FONT_SIZES
        _text(img, (self.size[0] // 2, 8), self.title, "black", big, "ma")
        last = max(self._panels) if self._panels else -1
        for i, (ylabel, ylim, yticks, _, legend) in sorted(self._panels.items()):
            x0, y0, x1, y1 = self._box(i)
            draw.rectangle((x0, y0, x1, y1), outline="#333333")
            offset = _offset(ylim)
            step = yticks[1] - yticks[0] if len(yticks) > 1 else 1.0
            for v in yticks:
                yv = round(y1 - (v - ylim[0]) / (ylim[1] - ylim[0]) * (y1 - y0))
                draw.line([(x0 - 4, yv), (x0, yv)], "#333333")
                if i > 0 and yv - y0 < 7:  # it would touch the label below the panel above
                    continue
                shown = round((v - offset) / step) * step  # the offset's round-off dropped
                _text(img, (x0 - 6, yv), _tick_label(shown, step), "black", small, "rm")
            if offset:
                text = f"{offset:+.12g}".replace("-", "−")
                _text(img, (x0 + 4, y0 + 2), text, "#333333", small)
            for v in self.xticks:
                xv = round(float(self._x(np.array(v))))
                draw.line([(xv, y1), (xv, y1 + 4)], "#333333")
                if i == last:
                    step_x = self.xticks[1] - self.xticks[0] if len(self.xticks) > 1 else 1.0
                    _text(img, (xv, y1 + 6), _tick_label(v, step_x), "black", small, "ma")
            label = _rotated(ylabel, font)
            keep = len(ylabel)
            while label.size[1] > y1 - y0 + _GAP and keep > 4:  # a long joint name: its middle
                keep -= 2
                head = ylabel[: keep // 2] + "…" + ylabel[len(ylabel) - (keep - keep // 2) :]
                label = _rotated(head, small)
            top = (y0 + y1) // 2 - label.size[1] // 2
            img.paste("black", (4, max(0, top)), label)
            if legend:
                self._legend(img, draw, legend, x1, y0, small)
        if last >= 0:
            _text(img, (self.size[0] // 2, self.size[1] - 4), "t [s]", "black", font, "md")
        path = Path(path)
        stop = getattr(_STOP, "flag", None)
        if stop is not None and stop.is_set():  # interrupted: the caller has gone
            return path
        path.parent.mkdir(parents=True, exist_ok=True)
        palette = Image.new("P", (1, 1))
        palette.putpalette(_PNG_PALETTE)
        indexed = img.quantize(palette=palette, dither=Image.Dither.NONE)
        png = {} if path.suffix.lower() == ".png" else {"format": "PNG"}  # .png: one plugin loaded
        indexed.save(path, compress_level=_PNG_COMPRESSION, compress_type=zlib.Z_RLE, **png)
        self._lines = None  # the large layer is not kept (but for the next figure: _layer)
        return path

    @staticmethod
    def _legend(img, draw, entries: Sequence[tuple[str, str]], x1: int, y0: int, size) -> None:
        font = _font(size)
        widths = [24 + 6 + round(font.getlength(label)) + 12 for _, label in entries]
        x = x1 - 6 - sum(widths)
        draw.rectangle((x - 4, y0 + 5, x1 - 6, y0 + 25), fill="white", outline="#cccccc")
        for (colour, label), w in zip(entries, widths, strict=True):
            draw.line([(x, y0 + 15), (x + 24, y0 + 15)], colour, 3 if colour == _REFERENCE else 2)
            _text(img, (x + 30, y0 + 15), label, "black", size, "lm")
            x += w


def _columns(y: NDArray, N: int) -> NDArray:
    """``y`` as (N, k): a (N,) trace is one column."""
    y = np.asarray(y, dtype=float)
    return y.reshape(N, 1) if y.ndim == 1 else y.reshape(N, y.shape[-1])


def _decimate(t: NDArray, y: NDArray, columns: int) -> tuple[NDArray, NDArray]:
    """(t, y) with at most 2·``columns`` points: for N > 2·columns samples, the minimum and
    the maximum of the samples of each of ``columns`` equal bins, at the bin's first time
    (NaN where a bin has no finite sample). y: (N, k)."""
    N = t.size
    if N <= 2 * columns:
        return t, y
    starts = np.linspace(0, N, columns + 1).astype(np.intp)[:-1]
    rows = np.ascontiguousarray(y.T)  # each trace contiguous: reduceat ~2× faster on 140 traces
    with np.errstate(invalid="ignore"):
        lo = np.fmin.reduceat(rows, starts, axis=1)
        hi = np.fmax.reduceat(rows, starts, axis=1)
    both = np.empty((2 * columns, y.shape[1]))
    both[0::2], both[1::2] = lo.T, hi.T
    return np.repeat(t[starts], 2), both


def _limits(arrays: Sequence[NDArray]) -> tuple[float, float]:
    """The y range of every finite value in ``arrays``, padded by 5 %."""
    finite = [a[np.isfinite(a)] for a in arrays]
    finite = [a for a in finite if a.size]
    if not finite:
        return -1.0, 1.0
    lo = min(float(a.min()) for a in finite)
    hi = max(float(a.max()) for a in finite)
    span = hi - lo
    if span <= 1e-12 * max(abs(lo), abs(hi), 1e-300):
        pad = 0.05 * abs(lo) if lo != 0 else 1.0
        return lo - pad, hi + pad
    return lo - 0.05 * span, hi + 0.05 * span


def _ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """Round values (1, 2, 2.5 or 5 × 10^k apart) inside [lo, hi], about ``target`` of them."""
    raw = (hi - lo) / max(target, 1)
    if not raw > 0 or not math.isfinite(raw):
        return [lo]
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * 0.999)
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return [k * step for k in range(first, last + 1)]


def _offset(ylim: tuple[float, float]) -> float:
    """A value subtracted from the tick labels when the range is tiny against its level
    (matplotlib's offset: labels that would need more than four significant digits)."""
    lo, hi = ylim
    mid = 0.5 * (lo + hi)
    if mid == 0 or (hi - lo) > 1e-3 * abs(mid):
        return 0.0
    digits = -math.floor(math.log10(hi - lo)) + 1
    return round(mid, digits) if digits < 300 else 0.0


def _tick_label(v: float, step: float) -> str:
    """``v`` with as many decimals as the tick step ``step`` needs (scientific beyond
    10⁵ or under 10⁻⁴); a Unicode minus."""
    if abs(v) < 1e-9 * abs(step):
        return "0"
    if abs(step) < 1e-4 or abs(v) >= 1e5:  # as many significant digits as the step needs
        digits = max(0, math.floor(math.log10(abs(v))) - math.floor(math.log10(abs(step))))
        text = f"{v:.{digits}e}"
    else:
        mant = step / 10.0 ** math.floor(math.log10(step))
        decimals = max(0, -math.floor(math.log10(step)) + (1 if abs(mant - 2.5) < 1e-6 else 0))
        text = f"{v:.{decimals}f}"
    return text.replace("-", "−")


_FONTS: LRUCache[object] = memo_table("sim.plots.fonts", 16)


def _font(size: int):
    """DejaVu Sans at ``size`` px (matplotlib's copy, else the system's, else Pillow's own)."""

    def load():
        from PIL import ImageFont

        for path in _font_paths():
            try:
                return ImageFont.truetype(str(path), size)
            except OSError:
                continue
        return ImageFont.load_default(size)

    return _FONTS.get_or_compute(size, load)


def _font_paths() -> list[Path]:
    paths = []
    spec = importlib.util.find_spec("matplotlib")  # located, not imported
    for root in (spec.submodule_search_locations or []) if spec else []:
        paths.append(Path(root) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf")
    paths.append(Path("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"))
    return paths


def _rotated(text: str, size: int):
    """``text`` at ``size`` px as a mask turned 90° counter-clockwise (a y-axis label)."""

    def render():
        from PIL import Image, ImageDraw

        font = _font(size)
        box = font.getbbox(text)
        mask = Image.new("L", (max(1, box[2] - box[0] + 2), max(1, box[3] - box[1] + 2)), 0)
        ImageDraw.Draw(mask).text((1 - box[0], 1 - box[1]), text, 255, font)
        return mask.rotate(90, expand=True)

    return _LABELS.get_or_compute((text, size, "rotated"), render)


_LABELS: LRUCache[object] = memo_table("sim.plots.labels", 1024)


def _text(img, xy: tuple[int, int], text: str, colour: str, size: int, anchor: str = "la"):
    """Draw ``text`` at ``size`` px with its ``anchor`` (Pillow's two letters) at ``xy`` [px]
    of ``img``: its antialiased mask, rendered once per (text, size, anchor) — tick labels,
    axis names and units repeat across a run's panels and figures — pasted in ``colour``."""

    def render():
        from PIL import Image, ImageDraw

        font = _font(size)
        left, top, right, bottom = font.getbbox(text, anchor=anchor)
        mask = Image.new("L", (max(1, right - left), max(1, bottom - top)), 0)
        ImageDraw.Draw(mask).text((-left, -top), text, 255, font, anchor=anchor)
        return mask, left, top

    mask, left, top = _LABELS.get_or_compute((text, size, anchor), render)
    img.paste(colour, (xy[0] + left, xy[1] + top), mask)
