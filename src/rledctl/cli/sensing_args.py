"""The run's own sensing from the command line: the scenario's ``measurement:`` section.

    --encoder-counts 131072     the encoders' counts per revolution (q rounded to them)
    --current-noise 0.01        the current sensor's noise std [A]
    --noise-seed 3              the seed of that noise

They change what the run measures (and so its metrics). The sensors a robustness study
*declares* for its sampled plants are spelt as such (``--declare-encoder-counts``,
``--declare-current-noise``: :mod:`rledctl.cli.uncertainty_args`), the seed of the sampled
plants ``--sample-seed``. Shared by ``simulate``, ``check`` and ``tune``.
"""

from __future__ import annotations

import argparse

from rledctl.cli.common import add_renamed_option

__all__ = ["add_sensing_arguments", "apply_sensing"]


def add_sensing_arguments(p: argparse.ArgumentParser) -> None:
    """The options of the module docstring, in their own argument group, and ``--seed``
    refused with the names that replace it."""
    g = p.add_argument_group(
        "the run's sensing", "what the run's own sensors measure (the scenario's measurement:)"
    )
    g.add_argument(
        "--encoder-counts",
        type=int,
        metavar="N",
        help="encoder counts per revolution of the run (measurement.encoder_counts)",
    )
    g.add_argument(
        "--current-noise",
        type=float,
        metavar="A",
        help="current-sensor noise std of the run [A] (measurement.current_noise_std)",
    )
    g.add_argument(
        "--noise-seed", type=int, metavar="N", help="seed of the run's noise (measurement.seed)"
    )
    add_renamed_option(
        p,
        "--seed",
        "--noise-seed N (the run's measurement noise) or --sample-seed N (the plants a "
        "robustness study samples from uncertainty:)",
    )


def apply_sensing(scenario, args: argparse.Namespace):
    """``scenario`` with the options given merged into its ``measurement`` section."""
    section = {}
    for option, key in (
        ("encoder_counts", "encoder_counts"),
        ("current_noise", "current_noise_std"),
        ("noise_seed", "seed"),
    ):
        value = getattr(args, option, None)
        if value is not None:
            section[key] = value
    return scenario.with_updates(measurement=section) if section else scenario
