"""Which reader a log path needs: :func:`load_log` (CSV, a saved result, a ROS 2 or ROS 1 bag).

One entry point for ``rledctl identify``'s LOG arguments, over the readers of
:mod:`rledctl.logs.joint_log` (CSV, result directories) and :mod:`rledctl.logs.bags` (bags);
every log it returns is validated against the robot and on uniform stamps.
:func:`load_logs` is the same, a log with gaps (dropped packets) split into its stretches
between them.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path

from rledctl.errors import ConfigError, Notice
from rledctl.logs.bags import BagTopics, read_bag
from rledctl.logs.conditioning import condition_log
from rledctl.logs.joint_log import (
    EffortSpec,
    JointLog,
    log_from_result_dir,
    parse_log_csv,
    resample_uniform,
    split_at_gaps,
    tidy_samples,
    validate_log,
)

__all__ = ["MIN_STRETCH", "load_log", "load_logs"]

#: Shortest stretch between gaps [s] that :func:`load_logs` keeps: the identification trims
#: 0.25 s plus three time constants of its mechanical filter (0.19 s at a 32 Hz cutoff, 0.6 s
#: at its lowest, 10 Hz) at each end of a log, which leaves nothing of a shorter one.
MIN_STRETCH = 1.0


def load_log(
    path: str | Path,
    robot,
    actuators=None,
    bag: BagTopics | None = None,
    *,
    effort: EffortSpec | None = None,
    mechanics_only: bool = False,
    time_unit: str = "s",
) -> JointLog:
    """Any log rledctl reads, validated and uniform: a CSV
    (:func:`~rledctl.logs.joint_log.read_log_csv`), a saved result directory
    (:func:`~rledctl.logs.joint_log.log_from_result_dir`), or a ROS 2 bag — a directory with
    ``metadata.yaml``, a ``.db3`` or a ``.mcap`` — or a ROS 1 ``.bag``
    (:func:`rledctl.logs.bags.read_bag`, read with ``bag``, a
    :class:`~rledctl.logs.bags.BagTopics`).

    A CSV or a bag is conditioned (:func:`~rledctl.logs.conditioning.condition_log`: a uniform
    clock from jittered stamps, the velocity channel's lag, dead effort channels);
    ``effort`` (:class:`~rledctl.logs.joint_log.EffortSpec`) says what its effort holds (current or
    torque, per-joint scale and sign); ``mechanics_only``: no voltages needed (a bag is then
    read without its voltage topic); ``time_unit``: the unit of a CSV's ``t`` column
    (:data:`~rledctl.logs.joint_log.TIME_UNITS`). A gap longer than
    :data:`~rledctl.logs.joint_log.MAX_GAP` periods is refused (:func:`load_logs` splits there)."""
    raw, lines = _read(path, robot, actuators, bag, effort, mechanics_only, time_unit)
    return _finish(path, raw, lines, robot, actuators)


def load_logs(
    path: str | Path,
    robot,
    actuators=None,
    bag: BagTopics | None = None,
    *,
    effort: EffortSpec | None = None,
    mechanics_only: bool = False,
    time_unit: str = "s",
) -> list[JointLog]:
    """:func:`load_log`'s log as its stretches between gaps longer than
    :data:`~rledctl.logs.joint_log.MAX_GAP` periods (:func:`~rledctl.logs.joint_log.split_at_gaps`:
    50 ms of dropped packets in a 1 kHz log), each validated and conditioned on its own (the
    identification filters each log apart: nothing is interpolated across a gap); a stretch
    too short to identify from (shorter than :data:`MIN_STRETCH` seconds) is left out, said
    in one :class:`~rledctl.errors.Notice`. One log when there is no gap.

    Raises:
        ConfigError: as :func:`load_log`; no stretch long enough.
    """
    raw, lines = _read(path, robot, actuators, bag, effort, mechanics_only, time_unit)
    if all(j in raw.joint_names for j in robot.joint_names):  # else validate_log says so
        raw, lines = tidy_samples(raw.select(robot.joint_names), lines)
    parts = split_at_gaps(raw, lines)
    if len(parts) == 1:
        return [_finish(path, raw, lines, robot, actuators)]
    kept = [(seg, seg_lines) for seg, seg_lines in parts if seg.duration >= MIN_STRETCH]
    short = [seg for seg, _ in parts if seg.duration < MIN_STRETCH]
    if not kept:
        longest = max(seg.duration for seg, _ in parts)
        raise ConfigError(
            f"{path}: {len(parts) - 1} gap(s) leave no stretch of at least {MIN_STRETCH:g} s "
            f"to identify from (the longest lasts {longest:.3g} s)"
        )
    if short:
        warnings.warn(
            f"{path}: {len(parts) - 1} gap(s) split the log into {len(parts)} stretches; "
            f"{len(short)} shorter than {MIN_STRETCH:g} s left out "
            f"({sum(seg.N for seg in short)} samples)",
            Notice,
            stacklevel=2,
        )
    else:
        warnings.warn(
            f"{path}: {len(parts) - 1} gap(s) split the log into {len(parts)} stretches, "
            "each identified on its own",
            Notice,
            stacklevel=2,
        )
    return [_finish(path, seg, seg_lines, robot, actuators) for seg, seg_lines in kept]


def _read(path, robot, actuators, bag, effort, mechanics_only, time_unit):
    """The log as read (not validated) and its lines (None: samples counted from 0)."""
    p = Path(path)
    if p.is_dir() and (p / "results.npz").is_file():
        return log_from_result_dir(p), None
    if (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix in (".db3", ".mcap", ".bag"):
        topics = bag or BagTopics()
        if mechanics_only:
            topics = replace(topics, voltage_topic=None)
        log = read_bag(p, robot, topics)
        if effort is not None:
            log = replace(
                log,
                I=effort.to_current(log.I, actuators, str(p)),
                info={
                    **log.info,
                    "effort": {"kind": effort.kind, "scale": effort.factors(robot.n).tolist()},
                },
            )
        return log, None
    if p.is_dir():
        raise ConfigError(
            f"{p}: a directory that is neither a saved result (results.npz) nor a ROS 2 bag "
            "(metadata.yaml)"
        )
    return parse_log_csv(
        p, robot, actuators, effort=effort, mechanics_only=mechanics_only, time_unit=time_unit
    )


def _finish(path, log, lines, robot, actuators) -> JointLog:
    """Validated, and conditioned (a CSV or a bag) or resampled (a saved result)."""
    p = Path(path)
    log = validate_log(log, robot, actuators, lines=lines)
    if p.is_dir() and (p / "results.npz").is_file():
        return resample_uniform(log)
    return condition_log(log)
