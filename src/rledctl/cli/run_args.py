"""The options of a scenario's run, and of the studies that search over it, declared once.

The run (the scenario's ``simulation:`` section and its backend)::

    --duration S        simulated time [s] (simulation.duration)
    --ts S              sample period Ts [s] (simulation.Ts)
    --backend {compiled,python}
    --trajectory FILE|NAME

The studies (``check``, ``tune``, ``excite``)::

    --points N          static points of the linearised stability check (default 12)
    --budget S          wall seconds after which a search begins nothing new (default 90)
    --no-sim            no closed-loop simulation: the search's own result

:func:`apply_run` folds the run's options into a scenario. Shared by ``simulate``,
``check``, ``tune``, ``excite``, ``compare`` and ``export`` (docs/cli.md, group ``run``
and ``study``).
"""

from __future__ import annotations

import argparse

from rledctl.cli.common import positive_float, positive_int

__all__ = ["POINTS", "add_run_arguments", "add_study_arguments", "apply_run"]

#: ``--points``' default: rledctl.studies.check.POINTS (not imported here: ``rledctl
#: --help`` loads no numerics; tests/test_cli_grammar.py holds the two equal), so that a
#: tuned scenario is certified at the points ``rledctl check`` linearises.
POINTS = 12

#: The backends (rledctl.sim.run.BACKENDS; tests/test_cli_grammar.py holds the two equal).
BACKENDS = ("compiled", "python")


def add_run_arguments(
    p: argparse.ArgumentParser,
    *,
    duration: bool = True,
    ts: bool = True,
    backend: bool = False,
    trajectory: bool = False,
) -> None:
    """The run's options of the module docstring, in their own argument group: each one
    that is true."""
    g = p.add_argument_group("the run", "the scenario's simulation: section, overridden")
    if trajectory:
        g.add_argument(
            "--trajectory",
            metavar="FILE|NAME",
            help="the reference: a trajectory YAML, a waypoint CSV or a named trajectory "
            "(default: the scenario's trajectory:)",
        )
    if duration:
        g.add_argument(
            "--duration",
            type=positive_float,
            metavar="S",
            help="simulated time [s] (default: the scenario's simulation.duration)",
        )
    if ts:
        g.add_argument(
            "--ts",
            type=positive_float,
            metavar="S",
            help="sample period Ts [s] (default: the scenario's simulation.Ts)",
        )
    if backend:
        g.add_argument(
            "--backend",
            choices=BACKENDS,
            default="compiled",
            help="simulation backend (default compiled)",
        )


def add_study_arguments(
    p: argparse.ArgumentParser,
    *,
    points: bool = False,
    budget: bool = False,
    no_sim: bool = False,
) -> None:
    """The studies' options of the module docstring: each one that is true."""
    if points:
        p.add_argument(
            "--points",
            type=positive_int,
            default=POINTS,
            metavar="N",
            help=f"static points q_d(t_j) of the linearised stability check (default {POINTS})",
        )
    if budget:
        p.add_argument(
            "--budget",
            type=positive_float,
            default=90.0,
            metavar="S",
            help="wall seconds [s] after which the search begins nothing new (default 90)",
        )
    if no_sim:
        p.add_argument(
            "--no-sim",
            action="store_true",
            help="no closed-loop simulation: the search's own result, not checked by a run",
        )


def apply_run(scenario, args: argparse.Namespace):
    """``scenario`` with ``--duration`` and ``--ts`` (those given) in its ``simulation``."""
    section = {}
    if getattr(args, "duration", None):
        section["duration"] = args.duration
    if getattr(args, "ts", None):
        section["Ts"] = args.ts
    return scenario.with_updates(simulation=section) if section else scenario
