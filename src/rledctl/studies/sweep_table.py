"""A sweep's table of runs: its columns, what *bounded* and *converged* mean, the
non-dominated front, the robustness summary, and the files written from them."""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.formats import format_value as fmt

__all__ = [
    "CONVERGED_RMS",
    "CONVERGED_RATIO",
    "RMS",
    "PEAK_U",
    "PEAK_I",
    "SweepTable",
    "write_report",
    "pareto_front",
    "summarize_robustness",
    "format_robustness",
    "best_rows",
    "format_best",
    "robustness_rows",
    "write_pareto_figure",
]


#: Converged: last-quarter RMS q̃ (max over joints) below this [rad] ...
CONVERGED_RMS = 1e-3


#: ... and first-second RMS q̃ / last-quarter RMS q̃ (both max over joints) at least this.
CONVERGED_RATIO = 5.0


#: Table columns of the trade-off: last-quarter RMS [rad], peak |u| [V], peak |I| [A].
RMS, PEAK_U, PEAK_I = "rms_last_quarter_max", "max_abs_u_overall", "max_abs_I_overall"


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


@dataclass(eq=False)
class SweepTable:
    """One row per point in point order (a list of dicts; no pandas).

    Columns: ``key``, the axes, ``controller``, ``status`` (ok | diverged | error), ``cause``,
    ``t_end`` [s], ``rms_last_quarter_max`` / ``rms_first_second_max`` [rad] (max over joints),
    ``convergence_ratio`` (their ratio), every metric of :attr:`SimResult.metrics` flattened per
    joint (``rms_q_tilde_last_quarter_0``, ...), ``wall_time_s`` (the point's run, build included:
    its Dask task's wall time), or, for a point run in an ensemble task
    (:func:`~rledctl.studies.sweep.plan_tasks`), ``ensemble_wall_time_s`` (that whole task's) and
    ``ensemble_points`` (the points it ran) instead — a point of an ensemble has no time of its own
    (:data:`~rledctl.studies.sweep.TIMING_COLUMNS`). ``ran``: runs executed by this call;
    ``reused``: points whose run was already in runs.jsonl; ``rerun``: reason → number of
    points run again because an input file (or rledctl's version) changed since their
    stored run.
    """

    rows: list[dict[str, Any]]
    columns: list[str]
    axes: tuple[str, ...] = ()
    ran: int = 0
    reused: int = 0
    rerun: dict[str, int] = field(default_factory=dict)
    files: dict[str, Path] = field(default_factory=dict)

    def failures(self) -> dict[str, dict[str, int]]:
        """Rows that are not ``ok``: status (``diverged`` / ``error``) → cause → count.

        Causes that differ only in their numbers count together (shown by the first one
        met), cut to their first clause (before `` at t = `` and ``;``).
        """
        out: dict[str, dict[str, int]] = {}
        shown: dict[tuple[str, str], str] = {}
        for r in self.rows:
            if r.get("status") in ("diverged", "error"):
                cause = str(r.get("cause") or "no cause recorded").split(" at t = ")[0]
                cause = cause.split(";")[0].strip()[:160]
                group = (r["status"], _NUMBER.sub("#", cause))
                label = shown.setdefault(group, cause)
                causes = out.setdefault(r["status"], {})
                causes[label] = causes.get(label, 0) + 1
        return out

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.rows)

    def column(self, name: str) -> np.ndarray:
        """A column as a float array (None → NaN) if numeric, else an object array."""
        values = [r.get(name) for r in self.rows]
        if all(v is None or isinstance(v, (int, float)) for v in values):
            return np.array([np.nan if v is None else float(v) for v in values])
        return np.array(values, dtype=object)

    def write_csv(self, path: str | Path) -> Path:
        """All rows as CSV (empty cell for a missing value)."""
        with open(path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.columns, restval="")
            writer.writeheader()
            for r in self.rows:
                writer.writerow({k: "" if v is None else v for k, v in r.items()})
        return Path(path)

    def write_parquet(self, path: str | Path) -> Path:
        """All rows as Parquet (pyarrow); a column of mixed types is stored as strings."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = {}
        for c in self.columns:
            values = [r.get(c) for r in self.rows]
            try:
                arrays[c] = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError):
                arrays[c] = pa.array([None if v is None else str(v) for v in values])
        pq.write_table(pa.table(arrays), path)
        return Path(path)


def write_report(table: SweepTable, out: Path, name: str) -> dict[str, Path]:
    """Write results.csv, results.parquet, pareto.png and summary.json; return their paths.

    ``summary.json``: the sweep's ``name``, point / ran / reused counts, ``rerun`` (why
    finished points ran again), ``failures`` (:meth:`SweepTable.failures`), status counts,
    the non-dominated runs (``best``) and :func:`summarize_robustness` (``robustness``).
    """
    files = {
        "csv": table.write_csv(out / "results.csv"),
        "parquet": table.write_parquet(out / "results.parquet"),
        "pareto": write_pareto_figure(table, out / "pareto.png"),
    }
    summary = {
        "sweep": name,
        "points": len(table),
        "ran": table.ran,
        "reused": table.reused,
        "rerun": table.rerun,
        "failures": table.failures(),
        "status": {
            s: sum(r["status"] == s for r in table.rows) for s in ("ok", "diverged", "error")
        },
        "best": [_best_entry(table, i) for i in pareto_front(table)],
        "robustness": summarize_robustness(table),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    files["summary"] = out / "summary.json"
    return files


def pareto_front(table: SweepTable, x: str = PEAK_U, y: str = RMS) -> list[int]:
    """Row indices of the non-dominated ``ok`` runs (minimise ``x`` and ``y``), sorted by y."""
    cand = [
        (float(r[y]), float(r[x]), i)
        for i, r in enumerate(table.rows)
        if r["status"] == "ok" and _finite(r.get(x)) and _finite(r.get(y))
    ]
    front, best_x = [], math.inf
    for _y, rx, i in sorted(cand):
        if rx < best_x:
            front.append(i)
            best_x = rx
    return front


def summarize_robustness(table: SweepTable, by: str = "controller") -> list[dict[str, Any]]:
    """Per value of ``by``: runs, status counts, bounded / converged shares, RMS and peaks.

    ``bounded``: status ok (finite, |q̇| and |I| within the scenario's limits to the end).
    ``converged``: bounded, last-quarter RMS q̃ (max over joints) < :data:`CONVERGED_RMS`
    and first-second / last-quarter RMS ≥ :data:`CONVERGED_RATIO`. Shares are over all runs
    of the group (errors included, and counted); medians and maxima over bounded runs.
    """
    groups: dict[Any, list[dict]] = {}
    for r in table.rows:
        groups.setdefault(r.get(by), []).append(r)
    out = []
    for name, rows in groups.items():
        ok = [r for r in rows if r["status"] == "ok"]
        conv = [
            r
            for r in ok
            if _finite(r.get(RMS))
            and r[RMS] < CONVERGED_RMS
            and _finite(r.get("convergence_ratio"))
            and r["convergence_ratio"] >= CONVERGED_RATIO
        ]

        def stat(col: str, f, rows=ok) -> float | None:
            vals = [float(r[col]) for r in rows if _finite(r.get(col))]
            return float(f(vals)) if vals else None

        out.append(
            {
                by: name,
                "runs": len(rows),
                "ok": len(ok),
                "converged": len(conv),
                "diverged": sum(r["status"] == "diverged" for r in rows),
                "error": sum(r["status"] == "error" for r in rows),
                "bounded_share": len(ok) / len(rows),
                "converged_share": len(conv) / len(rows),
                "rms_last_quarter_median": stat(RMS, np.median),
                "rms_last_quarter_worst": stat(RMS, np.max),
                "peak_u_median": stat(PEAK_U, np.median),
                "peak_u_worst": stat(PEAK_U, np.max),
                "peak_I_median": stat(PEAK_I, np.median),
                "peak_I_worst": stat(PEAK_I, np.max),
            }
        )
    return out


def robustness_rows(
    summary: list[dict[str, Any]], by: str = "controller"
) -> tuple[list[str], list[list[str]]]:
    """``(header, cells)`` of :func:`summarize_robustness`'s table (``rledctl sweep`` prints
    it; :func:`format_robustness` as Markdown)."""
    header = [
        by,
        "runs",
        "bounded",
        "converged",
        "diverged",
        "error",
        "RMS q̃ last ¼ median / worst [rad]",
        "peak |u| median / worst [V]",
        "peak |I| median / worst [A]",
    ]
    cells = [
        [
            str(s[by]),
            str(s["runs"]),
            f"{s['ok']} ({fmt(100 * s['bounded_share'])} %)",
            f"{s['converged']} ({fmt(100 * s['converged_share'])} %)",
            str(s["diverged"]),
            str(s["error"]),
            f"{fmt(s['rms_last_quarter_median'])} / {fmt(s['rms_last_quarter_worst'])}",
            f"{fmt(s['peak_u_median'])} / {fmt(s['peak_u_worst'])}",
            f"{fmt(s['peak_I_median'])} / {fmt(s['peak_I_worst'])}",
        ]
        for s in summary
    ]
    return header, cells


def format_robustness(summary: list[dict[str, Any]], by: str = "controller") -> str:
    """A Markdown table of :func:`summarize_robustness` (:func:`robustness_rows`)."""
    return _markdown(*robustness_rows(summary, by))


def best_rows(table: SweepTable, limit: int = 10) -> tuple[list[str], list[list[str]], int]:
    """``(header, cells, more)`` of the non-dominated set (RMS vs peak |u|) sorted by RMS:
    its first ``limit`` runs, and how many more there are (``rledctl sweep`` prints it;
    :func:`format_best` as Markdown)."""
    front = pareto_front(table)
    axes = [a for a in table.axes if len({str(r.get(a)) for r in table.rows}) > 1]
    cols = [*axes, RMS, PEAK_U, PEAK_I]
    cells = [[fmt(table.rows[i].get(c)) for c in cols] for i in front[:limit]]
    return cols, cells, max(0, len(front) - limit)


def format_best(table: SweepTable, limit: int = 10) -> str:
    """The non-dominated set (RMS vs peak |u|) sorted by RMS, as a Markdown table
    (:func:`best_rows`)."""
    header, cells, more = best_rows(table, limit)
    text = _markdown(header, cells)
    return text + (f"\n({more} more non-dominated runs in summary.json)" if more else "")


def _markdown(header: list[str], cells: list[list[str]]) -> str:
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |"]
    lines.append("|" + "---|" * len(header))
    lines += ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join(lines)


def write_pareto_figure(table: SweepTable, path: str | Path) -> Path:
    """RMS q̃ last quarter (max over joints) vs peak |u| and vs peak |I|, fronts highlighted."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullFormatter

    fig = Figure(figsize=(10.0, 4.2), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    groups = sorted({str(r.get("controller")) for r in table.rows})
    n_bad = sum(r["status"] != "ok" for r in table.rows)
    for k, (x, label) in enumerate(((PEAK_U, "peak |u| [V]"), (PEAK_I, "peak |I| [A]"))):
        ax = fig.add_subplot(1, 2, k + 1)
        for j, g in enumerate(groups):
            rows = [r for r in table.rows if r["status"] == "ok" and str(r.get("controller")) == g]
            xs = [r.get(x) for r in rows if _finite(r.get(x)) and _finite(r.get(RMS))]
            ys = [r[RMS] for r in rows if _finite(r.get(x)) and _finite(r.get(RMS))]
            ax.scatter(xs, ys, s=14, alpha=0.6, color=f"C{j}", label=g)
        front = [table.rows[i] for i in pareto_front(table, x=x)]
        if front:
            fx, fy = [r[x] for r in front], [r[RMS] for r in front]
            ax.step(fx, fy, where="post", color="k", lw=0.8)
            ax.scatter(fx, fy, s=40, facecolors="none", edgecolors="k", label="non-dominated")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(label)
        ax.set_ylabel("RMS q̃ last quarter, max over joints [rad]")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle(f"{len(table) - n_bad} bounded runs ({n_bad} diverged or failed, not shown)")
    fig.savefig(path)
    return Path(path)


def _best_entry(table: SweepTable, i: int) -> dict[str, Any]:
    r = table.rows[i]
    return {"key": r["key"], **{a: r.get(a) for a in table.axes}, RMS: r[RMS], PEAK_U: r[PEAK_U]}


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
