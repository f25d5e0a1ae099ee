"""Sweeps on Dask: completion, resume, divergence as data, determinism, errors, sampling."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rledctl.cli.main import main
from rledctl.errors import ConfigError
from rledctl.sim.scenario import load_scenario
from rledctl.studies.sweep import TIMING_COLUMNS, run_sweep
from rledctl.studies.sweep_file import load_sweep, scenario_for_point
from rledctl.studies.sweep_table import (
    RMS,
    format_best,
    format_robustness,
    pareto_front,
    summarize_robustness,
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
BASE = CONFIGS / "two_link_paper.yaml"

#: 4 runs of 0.05 s; the two with max_current = 1 A trip the divergence limit at once (the
#: paper's gains draw ~100 A in the first sample), the two others complete.
SMALL = f"""
name: small
base: {BASE}
sampling: grid
duration: 0.05
axes:
  controller.gains.kappa: [6, 8]
  simulation.max_current: [1.0, 1.0e4]
"""


def _write(directory: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = directory / name
    path.write_text(text)
    return path


def _without_wall_time(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def small(tmp_path_factory, dask_forkserver):
    """The small sweep, run once on a LocalCluster of 2 worker processes (run_sweep's own;
    its workers forked warm: conftest.py's dask_forkserver)."""
    import dask

    root = tmp_path_factory.mktemp("sweep")
    sweep_file = _write(root, SMALL)
    out = root / "out"
    with dask.config.set(dask_forkserver):
        table = run_sweep(load_sweep(sweep_file), out, workers=2, progress=False)
    return sweep_file, out, table


def test_small_sweep_completes_on_two_workers(small):
    _, out, table = small
    assert len(table) == 4 and table.ran == 4 and table.reused == 0
    assert sorted(r["status"] for r in table) == ["diverged", "diverged", "ok", "ok"]
    for name in ("runs.jsonl", "results.csv", "results.parquet", "pareto.png", "summary.json"):
        assert (out / name).is_file(), name
    import pyarrow.parquet as pq

    parquet = pq.read_table(out / "results.parquet")
    assert parquet.num_rows == 4 and "rms_q_tilde_last_quarter_0" in parquet.column_names
    assert len((out / "results.csv").read_text().splitlines()) == 5
    ok = [r for r in table if r["status"] == "ok"]
    assert all(math.isfinite(r[RMS]) and r["t_end"] == pytest.approx(0.05) for r in ok)
    assert {r["controller.gains.kappa"] for r in ok} == {6, 8}


def test_rerun_in_the_same_out_dir_runs_nothing_new(small):
    sweep_file, out, table = small
    lines = (out / "runs.jsonl").read_text().splitlines()
    again = run_sweep(load_sweep(sweep_file), out, workers=2, progress=False)
    assert (again.ran, again.reused) == (0, 4)
    assert (out / "runs.jsonl").read_text().splitlines() == lines
    assert again.rows == table.rows


def test_diverging_point_is_recorded_with_its_cause_and_the_others_complete(small):
    _, _, table = small
    for r in table:
        if r["simulation.max_current"] == 1.0:
            assert r["status"] == "diverged", r
            assert "exceeds max_current = 1" in r["cause"] and "at t = " in r["cause"]
            assert r["t_end"] < 1e-3
        else:
            assert r["status"] == "ok" and r["cause"] is None, r


def test_same_sweep_gives_the_same_table_twice(small, tmp_path, dask_cluster):
    """Seeded runs are bit-identical; this also runs through a scheduler address (another
    cluster's: conftest.py's, shared by the session)."""
    sweep_file, _, table = small
    address = dask_cluster.scheduler_address
    twice = run_sweep(load_sweep(sweep_file), tmp_path, scheduler=address, progress=False)
    assert twice.ran == 4
    assert twice.columns == table.columns
    assert _without_wall_time(twice.rows) == _without_wall_time(table.rows)


def test_pareto_front_and_summaries(small):
    _, out, table = small
    front = pareto_front(table)
    assert front and all(table.rows[i]["status"] == "ok" for i in front)
    rms = [table.rows[i][RMS] for i in front]
    assert rms == sorted(rms)
    (summary,) = summarize_robustness(table)
    assert summary["controller"] == "hybrid" and summary["runs"] == 4
    assert (summary["ok"], summary["diverged"], summary["bounded_share"]) == (2, 2, 0.5)
    assert summary["converged_share"] == 0.0  # 0.05 s: nothing converges yet
    assert "hybrid" in format_robustness([summary]) and "kappa" in format_best(table)
    assert json.loads((out / "summary.json").read_text())["status"]["diverged"] == 2


def test_cli_sweep_json_reuses_finished_runs(small, capsys):
    sweep_file, out, _ = small
    assert main(["sweep", str(sweep_file), "--out", str(out), "--json"]) == 3  # 2 diverged
    data = json.loads(capsys.readouterr().out)
    assert (data["points"], data["ran"], data["reused"]) == (4, 0, 4)


BAD = {
    "unknown key": ("axes:\n  measurement.seed: [1]\nsampels: 3\n", "sampels: unknown key"),
    "no axes": ("", "axes: missing"),
    "section": ("axes:\n  plan.x: [1]\n", "axes.plan.x: not a dotted path"),
    "scenario key": ("axes:\n  plant.inertia_scal: [1.0]\n", "plant.inertia_scal: unknown key"),
    "gain": ("axes:\n  controller.gains.kapa: [1]\n", "kapa: unknown gain"),
    "gain value": ("axes:\n  controller.gains.kappa: [-1]\n", "axes.controller.gains.kappa"),
    "controller": ("axes:\n  controller.name: [hybird]\n", "unknown controller 'hybird'"),
    "range order": ("axes:\n  plant.inertia_scale: {low: 2, high: 1}\n", "low ≤ high"),
    "range key": ("axes:\n  plant.inertia_scale: {lo: 1, high: 2}\n", "axes.plant.inertia_scale"),
    "grid range": ("axes:\n  plant.inertia_scale: {low: 1, high: 2}\n", "give a list or num"),
    "lhs samples": ("sampling: lhs\naxes:\n  plant.inertia_scale: [1]\n", "samples: missing"),
    "sampling": ("sampling: sobol\naxes:\n  plant.inertia_scale: [1]\n", "sampling:"),
    "index": ("axes:\n  plant.inertia_scale[0]: [1.0]\n", "not a list with an entry 0"),
    "yaml": ("axes: [unclosed\n", "malformed YAML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_files_give_one_config_error_line(case, tmp_path, capsys):
    body, expected = BAD[case]
    head = "" if case == "yaml" else f"name: bad\nbase: {BASE}\n"
    path = _write(tmp_path, head + body)
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "\n" not in msg and expected in msg, msg
    assert main(["sweep", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rledctl: error: "), err


def test_missing_base_names_the_key(tmp_path):
    path = _write(tmp_path, "name: x\nbase: nowhere.yaml\naxes:\n  measurement.seed: [1]\n")
    with pytest.raises(ConfigError, match=r"sweep.yaml: base: .*nowhere.yaml"):
        load_sweep(path)


RANDOM = f"""
name: sampled
base: {BASE}
sampling: {{sampling}}
samples: 10
seed: {{seed}}
axes:
  controller.gains.gamma_sq: {{{{low: 10, high: 90, log: true}}}}
  plant.payload.mass: {{{{low: 0.0, high: 0.5}}}}
  measurement.seed: {{{{low: 0, high: 9, integer: true}}}}
  controller.name: [hybrid, su1995]
"""


@pytest.mark.parametrize("sampling", ["grid", "random", "lhs"])
def test_point_generation_is_deterministic(sampling, tmp_path):
    if sampling == "grid":
        text = SMALL
    else:
        text = RANDOM.format(sampling=sampling, seed=0)
    first = load_sweep(_write(tmp_path, text, "a.yaml")).points()
    second = load_sweep(_write(tmp_path, text, "b.yaml")).points()
    assert first == second and len(first) == (4 if sampling == "grid" else 10)
    if sampling != "grid":
        other = load_sweep(_write(tmp_path, RANDOM.format(sampling=sampling, seed=1), "c.yaml"))
        assert other.points() != first


def test_lhs_stratifies_each_axis(tmp_path):
    sweep = load_sweep(_write(tmp_path, RANDOM.format(sampling="lhs", seed=3)))
    points = sweep.points()
    n = len(points)
    gamma_sq = np.array([p["controller.gains.gamma_sq"] for p in points])
    strata = np.floor(np.log(gamma_sq / 10) / np.log(90 / 10) * n).astype(int)  # log-uniform
    assert sorted(strata) == list(range(n)), gamma_sq
    mass = np.array([p["plant.payload.mass"] for p in points])
    assert sorted(np.floor(mass / 0.5 * n).astype(int)) == list(range(n)), mass
    assert sorted(p["measurement.seed"] for p in points) == list(range(10))
    names = [p["controller.name"] for p in points]
    assert names.count("hybrid") == names.count("su1995") == 5


def test_cross_gives_every_controller_the_same_samples(tmp_path):
    text = RANDOM.format(sampling="lhs", seed=0) + "cross: [controller.name]\n"
    points = load_sweep(_write(tmp_path, text)).points()
    assert len(points) == 20
    hybrid = [{k: v for k, v in p.items() if k != "controller.name"} for p in points[:10]]
    su = [{k: v for k, v in p.items() if k != "controller.name"} for p in points[10:]]
    assert hybrid == su and {p["controller.name"] for p in points[10:]} == {"su1995"}


def test_paths_helpers_resolve_into_the_scenario():
    base = load_scenario(BASE)
    sc = scenario_for_point(
        base,
        {
            "controller.gains.eta2": 3e-6,
            "controller.gains.gamma": 9.0,
            "controller.gains.epsilon": 0.5,
            "plant.payload.mass": 0.0,
            "plant.electrical.L_scale": 1.1,
        },
        duration=0.5,
    )
    gains = sc.spec.controller.gains
    assert gains["eta"] == [1e-11, 3e-6, 1e-6] and gains["gamma"] == 9.0
    assert "gamma_sq" not in gains and gains["boundary_layer"] == 0.5
    assert sc.spec.plant.payload is None and sc.spec.plant.electrical.L_scale == 1.1
    assert sc.spec.simulation.duration == 0.5
    ct = scenario_for_point(base, {"controller.name": "computed_torque"})
    assert ct.spec.controller.gains == {}


def test_bundled_sweeps_load():
    robust = load_sweep(CONFIGS / "sweeps" / "robustness_paper.yaml")
    points = robust.points()
    assert len(points) == robust.spec.samples * 4
    assert len({robust.key(p) for p in points}) == len(points)
    assert len(load_sweep(CONFIGS / "sweeps" / "paper_gains.yaml").points()) == 27


def test_a_run_that_raises_is_a_row_with_its_cause(tmp_path):
    """Γ with 3 entries for 2 joints passes the file check but fails when the run is built."""
    from rledctl.studies.sweep import _run_point

    sweep = load_sweep(_write(tmp_path, SMALL))
    row = _run_point(sweep, {"controller.gains.Gamma": [1.0, 2.0, 3.0]}, "k")
    assert row["status"] == "error" and row["controller"] == "hybrid"
    assert "ConfigError" in row["cause"] and "3 values for 2 joints" in row["cause"]
