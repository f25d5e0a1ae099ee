"""Which reader a log path needs: :func:`load_log` (CSV, a saved result, a ROS 2 bag).

One entry point for ``rledctl identify``'s LOG arguments, over the readers of
:mod:`rledctl.logs.joint_log` (CSV, result directories) and :mod:`rledctl.logs.bags` (rosbag2);
every log it returns is validated against the robot and on uniform stamps.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from rledctl.errors import ConfigError
from rledctl.logs.bags import BagTopics, read_bag
from rledctl.logs.conditioning import condition_log
from rledctl.logs.joint_log import (
    EffortSpec,
    JointLog,
    log_from_result_dir,
    read_log_csv,
    resample_uniform,
    validate_log,
)

__all__ = ["load_log"]


def load_log(
    path: str | Path,
    robot,
    actuators=None,
    bag: BagTopics | None = None,
    *,
    effort: EffortSpec | None = None,
    mechanics_only: bool = False,
) -> JointLog:
    """Any log rledctl reads, validated and uniform: a CSV (:func:`read_log_csv`), a saved
    result directory (:func:`log_from_result_dir`), or a ROS 2 bag — a directory with
    ``metadata.yaml``, a ``.db3`` or a ``.mcap`` (:func:`rledctl.logs.bags.read_bag`, read
    with ``bag``, a :class:`~rledctl.logs.bags.BagTopics`).

    A CSV or a bag is conditioned (:func:`~rledctl.logs.conditioning.condition_log`: a uniform
    clock from jittered stamps, the velocity channel's lag, dead effort channels);
    ``effort`` (:class:`~rledctl.logs.joint_log.EffortSpec`) says what its effort holds (current or
    torque, per-joint scale and sign); ``mechanics_only``: no voltages needed (a bag is then
    read without its voltage topic)."""
    p = Path(path)
    if p.is_dir() and (p / "results.npz").is_file():
        log = log_from_result_dir(p)
        return resample_uniform(validate_log(log, robot, actuators))
    if (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix in (".db3", ".mcap"):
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
        return condition_log(validate_log(log, robot, actuators))
    if p.is_dir():
        raise ConfigError(
            f"{p}: a directory that is neither a saved result (results.npz) nor a ROS 2 bag "
            "(metadata.yaml)"
        )
    return read_log_csv(
        p, robot, actuators, effort=effort, mechanics_only=mechanics_only, condition=True
    )
