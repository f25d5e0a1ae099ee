"""``rledctl simulate [ROBOT ACTUATORS | SCENARIO.yaml]``: one closed-loop run, its metrics.

Without arguments, the paper's canonical case (``configs/two_link_paper.yaml``);
``--controller``, ``--trajectory``, ``--duration`` and ``--ts`` override the scenario.
The output directory (``--out``, default ``out/simulate/<scenario name>``: the rule of
:mod:`rledctl.cli.output_args`) is checked before the
run: an existing result there is not replaced unless ``--force``, and the result, its
``signals.csv``, figures and ``scenario.yaml`` (the scenario as run, ``gains: auto``'s numbers
as a comment) are written in one atomic step (:meth:`rledctl.sim.results.SimResult.save`; a
signal during the CSV or the figures keeps the data alone).

Ctrl-C or SIGTERM during the run stops it and keeps what was simulated: the command says at
once that it saves the partial result (a second signal stops it without: the directory then
holds the previous result or nothing), writes the data (loadable as soon as it is written),
adds ``signals.csv`` only up to :data:`PARTIAL_EXTRAS_ROWS` logged samples and no figures
(``--partial-figures``: both, however many samples), and exits with 130 (SIGINT) / 143
(SIGTERM). A signal while a finished run's figures are drawn stops the drawing at once.
Anywhere else (the build, the checks, compiling) the signal ends the command at once.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rledctl.cli.common import add_switches, print_json, print_table, quiet_stdout
from rledctl.cli.output_args import add_output_arguments, output_dir
from rledctl.cli.robot_args import add_target_arguments, scenario_from_target
from rledctl.cli.run_args import add_run_arguments, apply_run
from rledctl.cli.sensing_args import add_sensing_arguments, apply_sensing
from rledctl.cli.uncertainty_args import add_uncertainty_arguments, apply_uncertainty
from rledctl.formats import format_value as fmt

#: Logged samples up to which the partial result of an interrupted run also gets its
#: ``signals.csv`` (beyond: the data only, so that stopping stays quick; ``--partial-figures``
#: writes it anyway, and the figures, which an interrupted run otherwise skips). ~0.2 s of
#: CSV on one core.
PARTIAL_EXTRAS_ROWS = 20_000


def configure(p: argparse.ArgumentParser) -> None:
    add_target_arguments(p, controller=True, plant=True)
    add_run_arguments(p, backend=True, trajectory=True)
    add_sensing_arguments(p)
    add_uncertainty_arguments(p)
    add_output_arguments(p, "simulate", "creates", force=True, figures=True)
    add_switches(
        p,
        (
            (
                "--partial-figures",
                "when the run is interrupted, also write the figures of the partial result, "
                "and signals.csv however long it is (default: no figures, signals.csv up to "
                f"{PARTIAL_EXTRAS_ROWS} logged samples; the data is always saved first)",
            ),
            ("--animate", "also write OUT/animation.html (3D, offline)"),
            (
                "--no-check",
                "skip the quick checks (holding torque, linearised sampled-data loop, the "
                "plant step's accuracy over the start-up)",
            ),
            (
                "--refuse-unstable",
                "do not simulate when the quick check predicts divergence (exit 1)",
            ),
        ),
    )
    p.add_argument(
        "--log-csv",
        metavar="FILE",
        help="also write the run as an identification log (t, q, I, u per joint; the "
        "scenario's sensing applied; every sample: sets simulation.log_every to 1; "
        "docs/identification.md)",
    )


def run(args: argparse.Namespace) -> int:
    from rledctl import interrupt
    from rledctl.sim.results import check_writable_result_dir
    from rledctl.sim.run import simulate

    scenario = apply_run(_scenario_from_args(args), args)
    sim = {}
    if args.log_csv:
        log_every = scenario.spec.simulation.log_every
        if log_every != 1:
            print(
                "rledctl: note: --log-csv logs every sample "
                f"(simulation.log_every {log_every} → 1)",
                file=sys.stderr,
            )
            sim["log_every"] = 1
    if sim:
        scenario = scenario.with_updates(simulation=sim)
    # before simulating: an existing result is kept unless --force; an unwritable place fails now
    out = check_writable_result_dir(output_dir(args, "simulate", scenario.name), force=args.force)
    setup = scenario.build()  # once: the checks, the run and the saved scenario share it
    if not args.no_check:
        from rledctl.studies.check import accuracy_warning, holding_warning, quick_check

        with quiet_stdout(args.json):
            unheld = holding_warning(setup)
            predicted = quick_check(setup)
        if unheld:
            print(f"rledctl: warning: the motors cannot hold the arm: {unheld}", file=sys.stderr)
        if predicted:
            text = "; ".join(predicted)
            print(f"rledctl: warning: check predicts divergence: {text}", file=sys.stderr)
        with quiet_stdout(args.json):
            inaccurate = accuracy_warning(setup)
        if inaccurate:
            print(f"rledctl: warning: {inaccurate}", file=sys.stderr)
        if predicted and args.refuse_unstable:
            print("rledctl: not simulated (--refuse-unstable)", file=sys.stderr)
            return 1
    if not args.no_figures:
        _warm_figures()
    with quiet_stdout(args.json):
        with interrupt.partial_runs():  # Ctrl-C / SIGTERM in the run: its partial result
            progress = None if not args.json else False
            result = simulate(setup, backend=args.backend, progress=progress)
        partial = result.info.get("status") == "interrupted"
        saved = _save_run(result, out, args, scenario, setup, partial)
        if saved is None:  # stopped by a second signal: the line is printed
            return interrupt.exit_code()
        figures, note, stopped = saved
        animation = None
        if args.animate and not (partial or stopped):
            from rledctl.cli.animate import write_for_run

            try:
                animation = write_for_run(result, scenario, out)
            except KeyboardInterrupt:
                interrupt.accept()
                stopped, note = True, " (without the animation)"
    metrics = result.metrics
    if args.log_csv and not (partial or stopped):
        _write_log(result, scenario, args.log_csv)
    for line in result.info.get("over_current_limit") or []:
        print(f"rledctl: warning: {line}", file=sys.stderr)
    for record in result.info.get("over_effort_limit") or []:
        print(f"rledctl: warning: {record['message']}", file=sys.stderr)
    if args.json:
        extra = {"animation": str(animation[0])} if animation else {}
        extra["divergence"] = result.info.get("divergence")  # {t, cause} or None
        extra["over_current_limit"] = result.info.get("over_current_limit") or []
        extra["over_effort_limit"] = result.info.get("over_effort_limit") or []
        extra["plant_friction"] = result.info.get("plant_friction")
        print_json({"scenario": scenario.name, "out": str(out), **extra, **metrics})
    else:
        _print_metrics(scenario.name, result, out, figures, scenario.build_robot().joint_types)
        if animation:
            print(animation[1])
    if partial:  # Ctrl-C / SIGTERM during the run: exit 130 / 143
        t_end = float(result.t[-1]) if result.t.size else 0.0
        msg = f"rledctl: interrupted at t = {fmt(t_end, 4)} s: partial result in {out}{note}"
        print(msg, file=sys.stderr)
        return interrupt.exit_code()
    if stopped:  # Ctrl-C / SIGTERM while the figures (or the animation) were written
        print(f"rledctl: interrupted: the result is in {out}{note}", file=sys.stderr)
        return interrupt.exit_code()
    return 0 if metrics["status"] == "ok" else 1


def _warm_figures() -> None:
    """Import the figures' modules and open their fonts on a daemon thread while the run
    simulates (:func:`~rledctl.sim.plots.warm_up`; the compiled loop releases the GIL): the
    first figure's one-off cost off the command's path. A failure is left to the figures."""
    import threading

    def warm() -> None:
        try:
            from rledctl.sim.plots import warm_up

            warm_up()
        except Exception:  # write_figures raises it where it is reported
            pass

    threading.Thread(target=warm, name="rledctl-figures-warm-up", daemon=True).start()


def _save_run(result, out: Path, args, scenario, setup, partial: bool):
    """Save ``result`` (module docstring): a finished run's data, ``signals.csv`` and figures
    in one write; a partial result's data, loadable as soon as it is in place, then
    ``signals.csv`` and the figures (only up to :data:`PARTIAL_EXTRAS_ROWS` samples). A
    partial result's save is said at once and a signal stops it; the first signal while a
    finished run's data is written is said too, and the data is saved anyway (a second stops
    it); one while its CSV or figures are written keeps the data alone.

    Returns ``(figure paths, a note for the last line, whether a signal stopped the
    saving)``, or None when a signal stopped it before the data was in place (the line
    saying so printed). An interrupted run's figures are skipped unless
    ``--partial-figures``: stopping never waits for them."""
    from rledctl import interrupt

    rows = int(result.t.size)
    t_end = float(result.t[-1]) if rows else 0.0
    what = "the partial result" if partial else "the result"
    data_only = " (data only: interrupted before signals.csv and the figures)"

    def say_saving() -> None:
        print(
            f"rledctl: saving {what} (t = {fmt(t_end, 4)} s, {rows} samples) to {out} …; "
            "Ctrl-C again to stop without it",
            file=sys.stderr,
            flush=True,
        )

    def data() -> bool:
        with interrupt.saving():  # a further signal stops it
            try:
                _save(result, out, scenario, setup)
            except KeyboardInterrupt:
                interrupt.accept()
                print(f"rledctl: interrupted: {what} was not saved ({_left(out)})", file=sys.stderr)
                return False
        return True

    if not partial:  # one write: the data, signals.csv and the figures
        written: list[Path] = []
        try:
            _save(result, out, scenario, setup, _extras(result, not args.no_figures, written))
        except KeyboardInterrupt as exc:
            interrupt.accept()
            if getattr(exc, "saved_data", False):  # in signals.csv or the figures: data kept
                return [], data_only, True
            say_saving()  # while the data was written: saved anyway
            return ([], data_only, True) if data() else None
        return [out / p.name for p in written], "", False
    say_saving()
    if not data():
        return None
    if not args.partial_figures and rows > PARTIAL_EXTRAS_ROWS:
        note = f" (data only: {rows} samples > {PARTIAL_EXTRAS_ROWS}; --partial-figures also "
        return [], note + "writes signals.csv and the figures)", False
    figures = not args.no_figures and args.partial_figures
    note = ""
    if not figures and not args.no_figures:
        note = " (without the figures: --partial-figures writes them)"
    with interrupt.saving():
        try:
            return _add_extras(result, out, figures), note, False
        except KeyboardInterrupt:
            interrupt.accept()
            return [], data_only, True


def _left(out: Path) -> str:
    from rledctl.sim.results import MANIFEST

    if (out / MANIFEST).is_file():
        return f"{out} holds the previous result"
    return f"nothing written to {out}"


def _save(result, out: Path, scenario=None, setup=None, extras=None) -> None:
    """Save ``result`` with ``scenario.yaml`` (the scenario as run, gains: auto's numbers as
    a comment, read from its ``setup``) and, given ``extras`` (:func:`_extras`),
    ``signals.csv`` and the figures: one atomic directory write
    (:meth:`~rledctl.sim.results.SimResult.save`); without, the data alone."""
    from rledctl.sim.scenario_file import write_scenario

    def also(tmp: Path) -> None:
        if scenario is not None:
            write_scenario(
                scenario, tmp / "scenario.yaml", dest_dir=out, header=_RUN_HEADER, setup=setup
            )

    result.save(out, also=also, csv=extras is not None, extras=extras)


def _extras(result, figures: bool, written: list[Path]):
    """What a save adds after the data: (with ``figures``) the figures, their paths
    appended to ``written``."""

    def write(tmp: Path) -> None:
        if figures:
            from rledctl.sim.plots import write_figures

            written.extend(write_figures(result, tmp))

    return write


def _add_extras(result, out: Path, figures: bool) -> list[Path]:
    """Add ``signals.csv`` and (with ``figures``) the figures to the saved ``out`` (a partial
    result's second atomic step: :func:`~rledctl.sim.results.add_files`); the figure paths."""
    from rledctl.sim.results import add_files

    written: list[Path] = []
    write = _extras(result, figures, written)

    def fill(tmp: Path) -> None:
        result.write_signals_csv(tmp / "signals.csv")
        write(tmp)

    add_files(out, fill)
    return [out / p.name for p in written]


_RUN_HEADER = (
    "The scenario this run simulated (rledctl simulate): `rledctl simulate scenario.yaml`\n"
    "reproduces it; command-line options are folded in."
)


def _write_log(result, scenario, path: str) -> None:
    """The run as an identification log (sensing applied), written atomically to ``path``."""
    from rledctl.logs.joint_log import log_from_result, write_log_csv
    from rledctl.sim.loop import Measurement

    if result.info.get("status") != "ok":
        print(f"rledctl: warning: the run did not complete: {path} not written", file=sys.stderr)
        return
    measurement = Measurement(**scenario.spec.measurement.model_dump())
    log = log_from_result(result, measurement, scenario.build_robot().joint_types)
    sensing = log.info["sensing"]
    write_log_csv(
        log,
        path,
        comments=(
            f"simulated: scenario {scenario.name}, robot {result.info.get('robot')}, "
            f"Ts {result.info.get('Ts')} s",
            f"sensing: encoder_counts {sensing['encoder_counts']}, current_noise_std "
            f"{sensing['current_noise_std']} A, seed {sensing['seed']}",
        ),
    )


def _scenario_from_args(args: argparse.Namespace):
    from rledctl.sim.scenario import NAMED_TRAJECTORIES, named_trajectory

    scenario = scenario_from_target("simulate", args)
    scenario = apply_sensing(apply_uncertainty(scenario, args), args)
    updates = {}
    if args.trajectory:
        path = Path(args.trajectory)
        if args.trajectory in NAMED_TRAJECTORIES:
            updates["trajectory"] = named_trajectory(args.trajectory, scenario.build_robot())
        elif path.suffix == ".csv":
            updates["trajectory"] = {"type": "csv", "path": str(path.resolve())}
        else:
            data = _read_yaml(args.trajectory)
            if isinstance(data, dict) and data.get("type") == "csv" and "path" in data:
                data["path"] = str((path.parent / data["path"]).resolve())
            updates["trajectory"] = data
    scenario = scenario.with_updates(**updates) if updates else scenario
    return scenario.without_urdf_friction() if args.no_urdf_friction else scenario


def _read_yaml(path: str):
    from rledctl.sim.scenario import read_yaml

    return read_yaml(path, "file")


def _print_metrics(name: str, result, out: Path, figures, joint_types=()) -> None:
    """The run's table; the q̃ columns of a prismatic joint say m (the headers, rad)."""
    m = result.metrics
    linear = [t == "prismatic" for t in joint_types] or [False] * len(m["joint_names"])
    status = m["status"]
    if status == "diverged":
        div = result.info.get("divergence") or {}
        print(f"{name}: DIVERGED at t = {fmt(div.get('t', float('nan')), 6)} s: {div.get('cause')}")
    rows = []
    for j, joint in enumerate(m["joint_names"]):
        rows.append(
            [
                joint,
                *(
                    fmt(m[key][j]) + (" m" if linear[j] else "")
                    for key in (
                        "rms_q_tilde_first_second",
                        "rms_q_tilde_last_quarter",
                        "max_abs_q_tilde_last_quarter",
                    )
                ),
                fmt(m["max_abs_u"][j]),
                fmt(m["max_abs_I"][j]),
            ]
        )
    wall = m.get("wall_time_s")
    timing = "wall —" if wall is None else f"wall {fmt(wall)} s"
    build = result.info.get("build_time_s")
    backend = f"{result.info.get('backend')} backend"
    vm = result.info.get("compiled_code") is False  # no C compiler: CasADi's VM ran the loop
    if vm:
        backend += " (CasADi's VM: no compiled code)"
    if build is not None:
        loop = "the loop" if vm else "or load the compiled loop"
        timing += f" (+ {fmt(build)} s to build {loop})"
    print(
        f"{name}: {backend}, Ts = {fmt(result.info.get('Ts'), 6)} s, "
        f"t_end = {fmt(m['t_end'], 6)} s, {timing}, status {status}"
    )
    print_table(
        [
            "joint",
            "RMS q̃ 1st s [rad]",
            "RMS q̃ last ¼",
            "max |q̃| last ¼",
            "max |u| [V]",
            "max |I| [A]",
        ],
        rows,
    )
    adaptive = []  # only what the law has: a law without α̂ or δ̂ prints neither
    if result.alpha_hat.shape[1]:
        inside = m["alpha_in_Pi"]
        adaptive.append(f"α̂ in Π: {'n/a (the law declares no Π)' if inside is None else inside}")
    if result.delta_hat.shape[1]:
        adaptive.append(f"δ̂ non-decreasing: {m['delta_hat_nondecreasing']}")
    if adaptive:
        print("; ".join(adaptive))
    print(f"results in {out}/ ({len(figures)} figures)")
