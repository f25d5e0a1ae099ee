"""Identification logs: what an arm (real or simulated) recorded, in one validated form.

A log is the measured record of a run: per sample the time t [s] and per joint the
measured position q [rad] (m for a prismatic joint), the measured armature current I [A] and
the voltage u [V] applied from that sample to the next (zero-order hold, as the
controller's u_k is held over [t_k, t_{k+1})). Its CSV form (docs/identification.md)::

    # optional comment lines (units, robot, source)
    t,q_<joint1>,...,q_<jointn>,I_<joint1>,...,I_<jointn>,u_<joint1>,...,u_<jointn>

one column per joint and quantity, named by the robot's joint names, columns in any order;
other columns (``q_des_<joint>`` of a result's ``signals.csv``, say) are ignored. What
loggers write is read as written too: a Universal Robots RTDE recording, ``rostopic echo -p
/joint_states`` and PlotJuggler's CSV export of a JointState topic.

What real arms log (no voltage) reads with ``mechanics_only=True``: ``t``, ``q_<joint>``,
the effort — ``I_<joint>`` [A] (current), ``tau_<joint>`` [N·m] (torque) or ``effort_<joint>``
(either, as :class:`EffortSpec` declares) — and optionally ``qd_<joint>`` [rad/s], the logged
velocity. :class:`EffortSpec` gives the effort's kind and its per-joint scale and sign to
SI units; a torque is turned into the current domain by the actuator file's K_N0.

:func:`read_log_csv` reads (:func:`parse_log_csv`: ``t`` in any of :data:`TIME_UNITS`,
epoch stamps subtracted exactly) and validates one (:func:`validate_log`): every joint's
columns present; the samples tidied as a logger meant them (:func:`tidy_samples`: rows with a
non-finite value are lost samples, repeated rows dropped, rows a few periods out of order
sorted); time strictly increasing, a plausible period (at most :data:`MAX_PERIOD`), no gap
longer than :data:`MAX_GAP` samples (:func:`split_at_gaps` cuts a log there), and the units
plausible (positions beyond the joint limits or velocities beyond the URDF's by the factor
180/π are degrees, a prismatic joint's by 1000 mm; currents beyond what the motors can carry
by :data:`UNIT_FACTOR` are mA; voltages beyond the supply are mV). Each failure is one
:class:`~rledctl.errors.ConfigError` line naming the file and the problem.
Irregular stamps are resampled onto a uniform grid (:func:`resample_uniform`: q and I
interpolated linearly, u held). :func:`log_from_result` turns a simulated run into a log with
the scenario's sensing applied (encoder rounding, current noise: the q and I the controller
saw), and :func:`write_log_csv` writes one atomically.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rledctl.errors import ConfigError, Notice

__all__ = [
    "EFFORT_KINDS",
    "MAX_GAP",
    "MAX_PERIOD",
    "MIN_SAMPLES",
    "QUANTITIES",
    "TIME_UNITS",
    "UNIT_FACTOR",
    "EffortSpec",
    "JointLog",
    "decimate_log",
    "log_columns",
    "log_from_result",
    "log_from_result_dir",
    "parse_log_csv",
    "read_log_csv",
    "resample_uniform",
    "split_at_gaps",
    "tidy_samples",
    "validate_log",
    "write_log_csv",
]

#: The per-joint quantities of a log and their units (column ``<quantity>_<joint>``).
QUANTITIES = {"q": "rad", "I": "A", "u": "V"}
#: Fewest samples a log must have.
MIN_SAMPLES = 50
#: Longest gap between two stamps, in median sample periods, that resampling may bridge.
MAX_GAP = 10.0
#: Longest median sample period [s] of a log (10 Hz): a longer one is a time unit that is not
#: the second (ms, µs, ns), or a log too slow to identify an arm's dynamics from.
MAX_PERIOD = 0.1
#: The units a log's ``t`` column may be written in, and their factor to seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: A first stamp at least this large [the column's unit] is subtracted in exact decimal
#: arithmetic before the stamps become float64 (unix-epoch seconds or nanoseconds).
_EXACT_OFFSET = 1e6
#: A magnitude this many times what the hardware allows reads as a wrong unit (mA, mV).
UNIT_FACTOR = 20.0
#: Relative spread of the sample periods below which stamps count as uniform.
UNIFORM_TOLERANCE = 1e-3
#: The kinds of logged effort and their units.
EFFORT_KINDS = {"current": "A", "torque": "N·m"}
#: A Universal Robots RTDE recording's columns (its ``record.py`` and ur_rtde's file
#: recording: ``timestamp`` [s since the controller started], then ``<field>_<k>`` for joint k
#: of a VECTOR6D field, comma- or space-delimited) and the quantity each is read as
#: (``<quantity>_<joint>``, joint k the robot's k-th actuated joint).
RTDE_FIELDS = {
    "actual_q": "q",
    "actual_qd": "qd",
    "actual_current": "I",
    "actual_current_as_torque": "tau",
}


@dataclass(frozen=True)
class EffortSpec:
    """What a log's effort channels hold: ``kind`` ``"current"`` [A] or ``"torque"`` [N·m]
    (the motor's torque at the joint, K_N·I), and ``scale``: one factor or one per joint
    (the sign included) from the logged unit to A or N·m — e.g. 0.001 for mA, −1 for a joint
    whose drive counts the other way. A torque is divided by K_N0 (the actuator file's) into
    the current domain the identification works in (then α̂ = α_a/K_N0)."""

    kind: str = "current"
    scale: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        if self.kind not in EFFORT_KINDS:
            raise ConfigError(
                f"effort: kind must be one of {', '.join(EFFORT_KINDS)}, got {self.kind!r}"
            )
        scale = np.atleast_1d(np.asarray(self.scale, float))
        if not np.all(np.isfinite(scale)) or np.any(scale == 0):
            raise ConfigError(f"effort: scale must be finite and non-zero, got {self.scale!r}")

    def factors(self, n: int) -> np.ndarray:
        """The scale per joint (n,)."""
        scale = np.atleast_1d(np.asarray(self.scale, float))
        if scale.size not in (1, n):
            raise ConfigError(f"effort: {scale.size} scale factors for {n} joints (give 1 or {n})")
        return np.broadcast_to(scale, (n,)).astype(float)

    def to_current(self, effort: np.ndarray, actuators, where: str) -> np.ndarray:
        """The logged effort (N, n) in amperes: × the scale, a torque ÷ K_N0."""
        effort = np.asarray(effort, float) * self.factors(effort.shape[1])
        if self.kind == "current":
            return effort
        if actuators is None:
            raise ConfigError(f"{where}: a torque effort needs the actuator file's K_N0")
        return effort / np.asarray(actuators.KN0, float)


@dataclass(frozen=True, eq=False)
class JointLog:
    """Samples of one logged run (N samples, n joints).

    Attributes:
        t: (N,) sample times [s], strictly increasing.
        q: (N, n) measured joint positions [rad] (prismatic: m).
        I: (N, n) measured armature currents [A] (a logged torque divided by K_N0).
        u: (N, n) voltages [V] applied over [t_k, t_{k+1}) (zero-order hold), or None
            (a log of the mechanics only: what real arms give).
        joint_names: the n joint names (the columns' suffixes).
        source: the file (or run) it came from, for messages.
        info: JSON-able metadata (e.g. the scenario and sensing of a simulated log).
        v: (N, n) logged joint velocities [rad/s], or None (then differentiated from q).
        dead: joints whose effort channel is dead (mostly exact zeros,
            :func:`~rledctl.logs.conditioning.dead_channels`): their rows are left out of the
            fit and the score, their motion is kept.
        filled: the times [s] of samples that were not measured but interpolated onto the
            uniform clock (a lost sample's slot:
            :func:`~rledctl.logs.conditioning.unmeasured_times`); the fit leaves out what its
            filters spread of them.
    """

    t: np.ndarray
    q: np.ndarray
    I: np.ndarray
    u: np.ndarray | None
    joint_names: tuple[str, ...]
    source: str = "<log>"
    info: dict = field(default_factory=dict)
    v: np.ndarray | None = None
    dead: tuple[str, ...] = ()
    filled: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.t, float).ravel()
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joint_names", tuple(str(j) for j in self.joint_names))
        n = len(self.joint_names)
        for name in (*QUANTITIES, "v"):
            if name in ("u", "v") and getattr(self, name) is None:
                continue
            a = np.asarray(getattr(self, name), float)
            if a.ndim == 1 and n == 1:
                a = a[:, None]
            if a.shape != (t.size, n):
                raise ConfigError(
                    f"{self.source}: {name}: expected ({t.size}, {n}) samples, got {a.shape}"
                )
            object.__setattr__(self, name, a)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def N(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def Ts(self) -> float:
        """The sample period [s]: (t_end − t_0)/(N − 1) when the stamps are uniform
        (:attr:`uniform`: the mean period, free of the stamps' round-off — the median of
        stamps rounded to float64 at t ≈ 1.7e9 s is off by up to 2.4e-7 s), else the median
        period."""
        if self.N < 2:
            return math.nan
        if self.uniform:
            return self.duration / (self.N - 1)
        return float(np.median(np.diff(self.t)))

    @property
    def duration(self) -> float:
        """t_end − t_0 [s]."""
        return float(self.t[-1] - self.t[0]) if self.N else 0.0

    @property
    def uniform(self) -> bool:
        """Whether the stamps are uniform to :data:`UNIFORM_TOLERANCE` of the median period."""
        if self.N < 2:
            return True
        dt = np.diff(self.t)
        median = float(np.median(dt))
        return bool(np.max(np.abs(dt - median)) <= UNIFORM_TOLERANCE * median)

    def select(self, joint_names) -> JointLog:
        """The log's columns reordered (and restricted) to ``joint_names``."""
        index = [self.joint_names.index(j) for j in joint_names]
        return replace(
            self,
            q=self.q[:, index],
            I=self.I[:, index],
            u=None if self.u is None else self.u[:, index],
            v=None if self.v is None else self.v[:, index],
            joint_names=tuple(joint_names),
            dead=tuple(j for j in self.dead if j in joint_names),
        )

    @property
    def has_voltage(self) -> bool:
        """Whether the log holds the voltages (the electrics can be identified)."""
        return self.u is not None


def log_columns(joint_names) -> list[str]:
    """The CSV header of a log: ``t`` then ``q_<joint>``, ``I_<joint>``, ``u_<joint>``."""
    return ["t"] + [f"{qty}_{j}" for qty in QUANTITIES for j in joint_names]


def write_log_csv(log: JointLog, path: str | Path, comments: tuple[str, ...] = ()) -> Path:
    """Write ``log`` as CSV (header :func:`log_columns`, ``%.17g``) atomically: into a
    temporary sibling renamed into place, so an interrupted write leaves no half file.

    ``comments`` become ``# ...`` lines before the header (units are always written).
    """
    path = Path(path)
    header = ["t"] + [f"{qty}_{j}" for qty in ("q", "I") for j in log.joint_names]
    parts = [log.t, log.q, log.I]
    if log.u is not None:
        header += [f"u_{j}" for j in log.joint_names]
        parts.append(log.u)
    if log.v is not None:
        header += [f"qd_{j}" for j in log.joint_names]
        parts.append(log.v)
    lines = [
        "# rledctl identification log: t [s]; per joint q [rad], I [A], u [V] "
        "(u held over [t_k, t_{k+1}))" + ("" if log.v is None else ", qd [rad/s]"),
        *(f"# {c}" for c in comments),
        ",".join(header),
    ]
    table = np.column_stack(parts)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the log: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write("\n".join(lines) + "\n")
            np.savetxt(fh, table, delimiter=",", fmt="%.17g")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_log_csv(
    path: str | Path,
    robot,
    actuators=None,
    *,
    effort: EffortSpec | None = None,
    mechanics_only: bool = False,
    condition: bool = False,
    time_unit: str = "s",
) -> JointLog:
    """Read a CSV log (module docstring, :func:`parse_log_csv`), validate it against ``robot``
    (and ``actuators``) with :func:`validate_log`, and resample irregular stamps
    (:func:`resample_uniform`, or with ``condition`` the data conditioning of
    :func:`~rledctl.logs.conditioning.condition_log`).

    Args:
        path: the CSV file.
        robot: the :class:`~rledctl.model.robot.RobotModel` whose joints the log must have.
        actuators: an :class:`~rledctl.model.actuators.ActuatorSet` for the current and
            voltage unit checks (None: those checks use only the log itself).
        effort: what the effort columns hold (:class:`EffortSpec`; default current [A],
            ``I_<joint>``).
        mechanics_only: the voltage columns are not needed (read when all are there).
        condition: condition the log (clock, velocity lag, dead channels) instead of the
            plain resampling.
        time_unit: the unit of the ``t`` column, one of :data:`TIME_UNITS` (``"ns"`` for
            the integer nanoseconds ROS tools write).

    Returns:
        The validated :class:`JointLog`, columns in the robot's joint order, uniform stamps.

    Raises:
        ConfigError: one line naming the file and the problem (a gap of more than
            :data:`MAX_GAP` periods included: :func:`rledctl.logs.readers.load_logs` splits the
            log there instead).
    """
    log, lines = parse_log_csv(
        path, robot, actuators, effort=effort, mechanics_only=mechanics_only, time_unit=time_unit
    )
    log = validate_log(log, robot, actuators, lines=lines)
    if condition:
        from rledctl.logs.conditioning import condition_log

        return condition_log(log)
    return resample_uniform(log)


def parse_log_csv(
    path: str | Path,
    robot,
    actuators=None,
    *,
    effort: EffortSpec | None = None,
    mechanics_only: bool = False,
    time_unit: str = "s",
) -> tuple[JointLog, list[int]]:
    """A CSV log as written (not validated: :func:`read_log_csv` is this and
    :func:`validate_log`), with the file's line number of each sample.

    Only the columns the log needs are read as numbers (``t``, ``q_``, the effort, ``u_`` and
    ``qd_`` of the robot's joints); a non-finite value in another column is ignored with it.
    A locked joint's ``q_`` column (not a gripper's) that leaves its locked value by more than
    0.02 is a warning: the model holds the links beyond it elsewhere.
    ``t`` is in ``time_unit`` (:data:`TIME_UNITS`) and returned in seconds; a first stamp of
    at least 10⁶ (unix-epoch seconds or nanoseconds) is subtracted in exact decimal
    arithmetic from every stamp before they become float64 (t then starts at 0 and
    ``info["t0"]`` holds the first stamp as written): the epoch in float64 would round the
    stamps to 2.4e-7 s (seconds) or 256 ns (nanoseconds).

    Raises:
        ConfigError: one line naming the file and the problem (the header, a cell that is not
            a number, a row of another width).
    """
    path = Path(path)
    where = str(path)
    if time_unit not in TIME_UNITS:
        raise ConfigError(
            f"{where}: time unit must be one of {', '.join(TIME_UNITS)}, got {time_unit!r}"
        )
    if not path.is_file():
        raise ConfigError(f"{where}: log file not found")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise ConfigError(f"{where}: not a text (UTF-8) CSV file") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read the log: {exc.strerror or exc}") from None
    numbered = [(k + 1, s.strip()) for k, s in enumerate(lines)]
    numbered = [(k, s) for k, s in numbered if s and not s.startswith("#")]
    if not numbered:
        raise ConfigError(f"{where}: empty log (no header line)")
    if '"' in numbered[0][1]:
        # quoted cells (a spreadsheet's export, csv.QUOTE_ALL): the quotes are not the values
        numbered = [(k, s.replace('"', "")) for k, s in numbered]
    if "," not in numbered[0][1] and ";" in numbered[0][1]:
        # semicolon-delimited (a spreadsheet's export where the comma is the decimal mark)
        numbered = [(k, s.replace(",", ".").replace(";", ",")) for k, s in numbered]
    if "," not in numbered[0][1] and len(numbered[0][1].split()) > 1:
        # space-delimited (an RTDE recording's default): the same cells, comma-delimited
        numbered = [(k, ",".join(s.split())) for k, s in numbered]
    header = [c.strip() for c in numbered[0][1].split(",")]
    header, rtde = _rtde_header(header, robot, where)
    if rtde is None and "%time" in header and "field.position0" in header:
        header, body, rtde = _rostopic_rows(header, numbered[1:], robot, where)
        numbered = [numbered[0], *body]
        time_unit = "ns"  # the format's own: integer nanoseconds since 1970
    elif rtde is None and "__time" in header and any(c.endswith("/position") for c in header):
        header, body, rtde = _plotjuggler_rows(header, numbered[1:], robot, where)
        numbered = [numbered[0], *body]
        time_unit = "s"  # the format's own: seconds (since 1970 for a bag's stamps)
    if rtde:
        warnings.warn(f"{where}: read as {rtde}", Notice, stacklevel=2)
    effort = effort or EffortSpec()
    names, columns = _header_columns(header, robot, where, effort, mechanics_only)
    rows = numbered[1:]
    if not rows:
        raise ConfigError(f"{where}: the log has a header but no data rows")
    data = _numbers(rows, len(header), where)
    index = {c: k for k, c in enumerate(header)}

    def block(prefix):
        cols = columns.get(prefix)
        return None if cols is None else data[:, [index[c] for c in cols]]

    _check_locked(robot, header, data, where)
    t, info = _stamps(data[:, index["t"]], rows, index["t"], TIME_UNITS[time_unit])
    if time_unit != "s":
        info["time_unit"] = time_unit
    log = JointLog(
        t=t,
        q=block("q"),
        I=effort.to_current(block("effort"), actuators, where),
        u=block("u"),
        joint_names=robot.joint_names,
        source=where,
        info={
            **info,
            "columns_ignored": [c for c in header if c not in names],
            **({"format": rtde} if rtde else {}),
            "effort": {"kind": effort.kind, "scale": effort.factors(robot.n).tolist()},
        },
        v=block("qd"),
    )
    return log, [k for k, _ in rows]


def _check_locked(robot, header: list[str], data: np.ndarray, where: str) -> None:
    """A warning for each joint the model locks (not a gripper's) whose logged ``q_<joint>``
    leaves its locked value by more than 0.02 (rad or m): the links beyond it were not where
    the model holds them, so the identified dynamics are another arm's."""
    grippers = set(getattr(robot, "gripper_joints", ()) or ())
    for j, value in zip(robot.locked_joints, robot.locked_values, strict=True):
        column = f"q_{j}"
        if j in grippers or column not in header:
            continue
        q = data[:, header.index(column)]
        q = q[np.isfinite(q)]
        if q.size and np.max(np.abs(q - value)) > 0.02:
            warnings.warn(
                f"{where}: joint '{j}' is locked at {value:.4g} in the model, but the log's "
                f"{column} spans [{q.min():.4g}, {q.max():.4g}]: the links beyond it were "
                "elsewhere (lock it at its logged value, or actuate it)",
                stacklevel=3,
            )


def _stamps(t: np.ndarray, rows, column: int, unit: float) -> tuple[np.ndarray, dict]:
    """The ``t`` column in seconds, and ``{"t0": first stamp as written}`` when it was
    subtracted exactly (:func:`parse_log_csv`)."""
    first = t[0]
    if not (np.isfinite(first) and abs(first) >= _EXACT_OFFSET):
        return t * unit, {}
    from decimal import Decimal, InvalidOperation

    try:
        cells = [Decimal(text.split(",")[column].strip()) for _, text in rows]
    except InvalidOperation:  # a non-finite cell: the float column, rebased
        return (t - first) * unit, {"t0": float(first)}
    origin = cells[0]
    exact = np.array([float(c - origin) for c in cells]) * unit
    return exact, {"t0": str(origin)}


def log_from_result_dir(directory: str | Path) -> JointLog:
    """The identification log of a saved result (``rledctl simulate --out DIR``): its run with
    the sensing of the ``scenario.yaml`` saved beside it (:func:`log_from_result`)."""
    from rledctl.sim.loop import Measurement
    from rledctl.sim.results import SimResult
    from rledctl.sim.scenario import load_scenario

    d = Path(directory)
    result = SimResult.load(d)
    if not (d / "scenario.yaml").is_file():
        raise ConfigError(f"{d}: no scenario.yaml beside the result (its sensing is unknown)")
    scenario = load_scenario(d / "scenario.yaml")
    measurement = Measurement(**scenario.spec.measurement.model_dump())
    try:
        log = log_from_result(result, measurement, scenario.build_robot().joint_types)
    except ConfigError as exc:
        raise ConfigError(f"{d}: {exc}") from None
    return replace(log, source=str(d))


def validate_log(log: JointLog, robot, actuators=None, lines: list[int] | None = None) -> JointLog:
    """Check a log against the robot (module docstring); return it in the robot's joint order.

    The samples are first tidied (:func:`tidy_samples`: rows with a non-finite value dropped
    as lost samples, repeated rows dropped, stamps out of order by a few periods sorted).
    Checks, each failing with one :class:`ConfigError` line naming ``log.source``: the
    robot's joints all present; at least :data:`MIN_SAMPLES` samples; time strictly
    increasing; a median period of at most :data:`MAX_PERIOD` (a longer one names the time
    unit that would make it plausible: ms, µs, ns); no gap longer than :data:`MAX_GAP` median
    periods (:func:`split_at_gaps` splits there instead); positions
    within the joint limits (beyond them by ~180/π: degrees; a prismatic joint beyond them by
    ~1000: mm), velocities within
    :data:`UNIT_FACTOR` × the URDF's (beyond them by ~180/π: degrees); currents within
    :data:`UNIT_FACTOR` × what the motor can carry (its ``current_limit``, else the stall
    current voltage_limit/R0, else the largest logged |u|/R0: beyond it, mA); voltages within
    :data:`UNIT_FACTOR` × the ``voltage_limit`` (beyond it, mV). ``lines`` are the file's
    line of each sample, for messages (None: samples are counted from 0).

    A continuous joint's position that wraps (a step of more than π [rad] between two samples,
    as drivers that report it in (−π, π] write) is unwrapped (``np.unwrap``: ±2π from the step
    on), so that q is the continuous angle whose differences are the motion; the joints and
    their number of wraps are in ``info["unwrapped"]``.
    """
    where = log.source
    missing = [j for j in robot.joint_names if j not in log.joint_names]
    if missing:
        raise ConfigError(
            f"{where}: joint(s) {', '.join(missing)} of {robot.name} not in the log "
            f"(it has {', '.join(log.joint_names) or 'none'})"
        )
    log = log.select(robot.joint_names)
    log, lines = tidy_samples(log, lines)

    def at(k: int) -> str:
        return f"line {lines[k]}" if lines is not None else f"sample {k}"

    if log.N < MIN_SAMPLES:
        raise ConfigError(
            f"{where}: only {log.N} samples (at least {MIN_SAMPLES} are needed to identify)"
        )
    dt = np.diff(log.t)
    Ts = float(np.median(dt))
    _check_period(log, Ts)
    if np.max(dt) > MAX_GAP * Ts:
        k = int(np.argmax(dt))
        raise ConfigError(
            f"{where}: {at(k + 1)}: a gap of {dt[k]:.3g} s after t = {log.t[k]:.9g} s "
            f"({dt[k] / Ts:.3g} sample periods of {Ts:.3g} s; at most {MAX_GAP:g} can be "
            "resampled; rledctl identify and load_logs split the log there)"
        )
    log = _unwrap_continuous(log, robot)
    _check_units(log, robot, actuators)
    return log


def tidy_samples(
    log: JointLog, lines: list[int] | None = None
) -> tuple[JointLog, list[int] | None]:
    """The log's samples as a logger meant them, and their lines (``lines``: the file's line
    of each sample, None: counted from 0):

    - a row with a non-finite value (NaN, ±inf) in t, q, the effort, u or q̇ is a lost sample:
      dropped (the conditioning fills one missing period; a longer run is a gap);
    - stamps out of order by at most :data:`MAX_GAP` median periods (a logger's threads or a
      network reordering) are sorted; a step back by more (two runs in one file) is refused;
    - a row repeating the one before (same stamp, same values: a message logged twice) is
      dropped; two different rows at one stamp are refused.

    What was done is counted in ``info["tidied"]`` and said in one
    :class:`~rledctl.errors.Notice`.

    Raises:
        ConfigError: a column with no finite value, no row with every value finite, a step
            back in time, two different samples at one stamp.
    """
    where = log.source
    named = lines is not None
    lines = list(range(log.N)) if lines is None else list(lines)

    def at(k: int) -> str:
        return f"line {lines[k]}" if named else f"sample {k}"

    fields = [("t", log.t[:, None])] + [
        (name, getattr(log, name))
        for name in ("q", "I", "u", "v")
        if getattr(log, name) is not None
    ]
    table = np.column_stack([a for _, a in fields])
    labels = ["t"] + [
        f"{'qd' if n == 'v' else n}_{j}" for n, _ in fields[1:] for j in log.joint_names
    ]
    done: dict[str, int] = {}
    finite = np.isfinite(table)
    if not finite.all():
        dead = np.flatnonzero(~finite.any(axis=0))
        if dead.size:
            raise ConfigError(
                f"{where}: column {labels[dead[0]]} has no finite value (every value must be "
                "a finite number)"
            )
        keep = finite.all(axis=1)
        if not keep.any():
            k, c = np.argwhere(~finite)[0]
            raise ConfigError(
                f"{where}: no row has every value finite ({at(int(k))}: {labels[c]} is "
                f"{table[k, c]!r}; are two kinds of rows interleaved?)"
            )
        done["non_finite_rows_dropped"] = int(np.sum(~keep))
        table = table[keep]
        lines = [x for x, k in zip(lines, keep, strict=True) if k]
    t = table[:, 0]
    dt = np.diff(t)
    if np.any(dt < 0):
        positive = dt[dt > 0]
        Ts = float(np.median(positive)) if positive.size else math.inf
        k = int(np.argmin(dt)) + 1
        if -dt[k - 1] > MAX_GAP * Ts:
            raise ConfigError(
                f"{where}: {at(k)}: t = {t[k]:.9g} s goes back {t[k - 1] - t[k]:.3g} s from the "
                f"previous t = {t[k - 1]:.9g} s ({(t[k - 1] - t[k]) / Ts:.3g} sample periods: "
                "two runs in one file? give each as its own log)"
            )
        order = np.argsort(t, kind="stable")
        done["reordered_rows"] = int(np.sum(order != np.arange(t.size)))
        table, lines = table[order], [lines[k] for k in order]
        t = table[:, 0]
        dt = np.diff(t)
    if np.any(dt == 0):
        same = np.flatnonzero(dt == 0)
        differ = same[np.any(table[same + 1] != table[same], axis=1)]
        if differ.size:
            k = int(differ[0]) + 1
            raise ConfigError(
                f"{where}: {at(k)}: t = {t[k]:.9g} s is not after the previous t = "
                f"{t[k - 1]:.9g} s, with other values (time must increase strictly)"
            )
        keep = np.ones(t.size, bool)
        keep[same + 1] = False
        done["repeated_rows_dropped"] = int(same.size)
        table, lines = table[keep], [x for x, k in zip(lines, keep, strict=True) if k]
    if not done:
        return log, lines if named else None
    warnings.warn(
        f"{where}: " + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in done.items()),
        Notice,
        stacklevel=2,
    )
    n, parts, col = log.n, {}, 1
    for name, _ in fields[1:]:
        parts[name] = table[:, col : col + n]
        col += n
    tidied = replace(log, t=table[:, 0], **parts, info={**log.info, "tidied": done})
    return tidied, lines if named else None


def split_at_gaps(
    log: JointLog, lines: list[int] | None = None, max_gap: float = MAX_GAP
) -> list[tuple[JointLog, list[int] | None]]:
    """The log's stretches between gaps longer than ``max_gap`` median periods (dropped
    packets, a logger paused), each with its lines (None if ``lines`` is None); the log
    itself when it has none. A stretch's source names it (``… (stretch 2 of 3: t = …)``), its
    info is the log's with ``info["segment"]`` = (its number, how many, its first and last t
    [s]). Expects increasing stamps
    (:func:`tidy_samples`)."""
    if log.N < 3:
        return [(log, lines)]
    dt = np.diff(log.t)
    Ts = float(np.median(dt))
    cuts = np.flatnonzero(dt > max_gap * Ts) + 1
    if cuts.size == 0:
        return [(log, lines)]
    bounds = [0, *cuts.tolist(), log.N]
    out = []
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        part = slice(a, b)
        segment = replace(
            log,
            t=log.t[part],
            q=log.q[part],
            I=log.I[part],
            u=None if log.u is None else log.u[part],
            v=None if log.v is None else log.v[part],
            source=f"{log.source} (stretch {k + 1} of {len(bounds) - 1}: t = "
            f"{log.t[a]:.6g}…{log.t[b - 1]:.6g} s)",
            info={
                **log.info,
                "segment": [k + 1, len(bounds) - 1, float(log.t[a]), float(log.t[b - 1])],
            },
        )
        out.append((segment, None if lines is None else list(lines[part])))
    return out


def _check_period(log: JointLog, Ts: float) -> None:
    """A median period above :data:`MAX_PERIOD`: one line naming the time unit(s) that would
    put it between 10 µs and MAX_PERIOD."""
    if Ts <= MAX_PERIOD:
        return
    fits = [u for u, f in TIME_UNITS.items() if f < 1 and 1e-5 <= Ts * f <= MAX_PERIOD]
    hint = (
        f"t in {' or '.join(fits)}? declare it (--time-unit {fits[0]})"
        if fits
        else "too slow a log to identify an arm's dynamics from"
    )
    raise ConfigError(
        f"{log.source}: the median sample period is {Ts:.4g} s, longer than "
        f"{MAX_PERIOD:g} s ({hint}; t must be in seconds)"
    )


def _unwrap_continuous(log: JointLog, robot) -> JointLog:
    """``log`` with its continuous joints' positions unwrapped (validate_log's docstring)."""
    wraps = {}
    q = log.q
    for i, kind in enumerate(robot.joint_types):
        if kind != "continuous":
            continue
        steps = int(np.sum(np.abs(np.diff(q[:, i])) > math.pi))
        if steps:
            if q is log.q:
                q = q.copy()
            q[:, i] = np.unwrap(q[:, i])
            wraps[log.joint_names[i]] = steps
    if not wraps:
        return log
    return replace(log, q=q, info={**log.info, "unwrapped": wraps})


def resample_uniform(log: JointLog, Ts: float | None = None) -> JointLog:
    """The log on the uniform grid t_0 + k·Ts (default Ts: the median period) when its stamps
    are not uniform (else the log itself): q and I linearly interpolated, u held (the value
    of the last stamp at or before the grid time, the zero-order hold the log describes)."""
    if Ts is None and log.uniform:
        return log
    Ts = log.Ts if Ts is None else float(Ts)
    grid = log.t[0] + Ts * np.arange(int(math.floor(log.duration / Ts + 1e-9)) + 1)

    def interp(x):
        if x is None:
            return None
        return np.column_stack([np.interp(grid, log.t, x[:, i]) for i in range(log.n)])

    held = np.clip(np.searchsorted(log.t, grid + 1e-9 * Ts, side="right") - 1, 0, log.N - 1)
    info = {**log.info, "resampled": {"Ts": Ts, "from_samples": log.N, "method": "interpolated"}}
    u = None if log.u is None else log.u[held]
    from rledctl.logs.conditioning import unmeasured_times

    filled = (*log.filled, *unmeasured_times(grid, log.t, Ts))
    return replace(
        log,
        t=grid,
        q=interp(log.q),
        I=interp(log.I),
        u=u,
        v=interp(log.v),
        info=info,
        filled=filled,
    )


def decimate_log(log: JointLog, factor: int) -> JointLog:
    """The log at 1/``factor`` of its rate, as a drive logging slower than it switches would
    record it: q and I sampled every ``factor``-th sample, u the mean of the ``factor`` held
    voltages of each new interval (the voltage held over it on average, so ∫u dt is kept
    exactly). Trailing samples that do not fill an interval are dropped."""
    factor = int(factor)
    if factor < 1:
        raise ConfigError(f"decimate_log: factor must be >= 1, got {factor}")
    if factor == 1:
        return log
    if log.u is None:
        raise ConfigError(f"{log.source}: decimate_log needs the voltages (u)")
    M = (log.N - 1) // factor
    idx = factor * np.arange(M + 1)
    u = log.u[: M * factor].reshape(M, factor, log.n).mean(axis=1)
    u = np.vstack([u, log.u[idx[-1]][None]])
    info = {**log.info, "decimated": {"factor": factor, "from_Ts": log.Ts}}
    v = None if log.v is None else log.v[idx]
    return replace(log, t=log.t[idx], q=log.q[idx], I=log.I[idx], u=u, v=v, info=info)


def log_from_result(result, measurement, joint_types, Ts: float | None = None) -> JointLog:
    """The identification log of a simulated run: its q and I as the controller saw them.

    Args:
        result: a :class:`~rledctl.sim.results.SimResult` logged at every controller sample
            (``log_every`` 1: u_k is then the voltage held over the log's own interval).
        measurement: the run's :class:`~rledctl.sim.loop.Measurement`: q is rounded to the
            encoder (Δ·floor(q/Δ + ½)) and I gets σ_I·ν_k with ν_k the same seeded draws the
            run's controller received (both backends draw ν_k ~ N(0, 1)ⁿ in sample order).
        joint_types: the robot's joint types (the encoder resolution of prismatic joints).
        Ts: the controller's sample period [s] (default ``result.info["Ts"]``).

    Raises:
        ConfigError: the run diverged or did not log every sample.
    """
    from rledctl.sim.loop import encoder_quantum

    info = result.info
    if info.get("status", "ok") != "ok":
        raise ConfigError(
            f"the run did not complete (status {info.get('status')}): not an identification log"
        )
    if int(info.get("log_every", 1)) != 1:
        raise ConfigError(
            f"the run logged one sample in {info.get('log_every')}: an identification log "
            "needs every sample (simulation.log_every: 1), so that u is the voltage held "
            "over each logged interval"
        )
    Ts = float(info.get("Ts") if Ts is None else Ts)
    k = np.rint(result.t / Ts).astype(np.int64)
    q = np.array(result.q, float)
    quantum = encoder_quantum(measurement, joint_types)
    if quantum is not None:
        q = quantum * np.floor(q / quantum + 0.5)
    I = np.array(result.I, float)
    std = float(measurement.current_noise_std)
    if std != 0.0:
        I = I + std * _noise_draws(measurement.seed, k, result.n)
    sensing = {
        "encoder_counts": measurement.encoder_counts,
        "current_noise_std": std,
        "seed": measurement.seed,
    }
    return JointLog(
        t=result.t,
        q=q,
        I=I,
        u=result.u,
        joint_names=result.joint_names,
        source=f"<run of {info.get('robot', 'a robot')}>",
        info={"simulated": True, "sensing": sensing, "robot": info.get("robot")},
    )


# --------------------------------------------------------------------------- helpers


def _noise_draws(seed: int, k: np.ndarray, n: int) -> np.ndarray:
    """ν_k (len(k), n) of the loop's noise stream (one N(0, 1)ⁿ draw per sample, in order)."""
    rng = np.random.default_rng(seed)
    out = np.empty((k.size, n))
    chunk, start = 65536, 0
    k_max = int(k.max(initial=-1))
    while start <= k_max:
        block = rng.standard_normal((min(chunk, k_max + 1 - start), n))
        sel = (k >= start) & (k < start + block.shape[0])
        out[sel] = block[k[sel] - start]
        start += block.shape[0]
    return out


def _rostopic_rows(header: list[str], rows, robot, where: str):
    """``rostopic echo -p /joint_states`` (ROS 1's CSV of a ``sensor_msgs/JointState``:
    ``%time``, ``field.header.stamp`` in ns, then ``field.name<k>``, ``field.position<k>``,
    ``field.velocity<k>``, ``field.effort<k>`` per array entry) as rledctl's columns: ``t``
    (the header stamp, ``%time`` where it is 0), ``q_``, ``qd_`` (when the messages carry
    velocities), ``effort_`` of the joint each row names at k. Rows of another width or
    naming none of the robot's joints (another driver publishing on the topic: a gripper's)
    are dropped and counted; a row naming only some of them is refused. Returns (the header,
    the rows as (line, text), the note of how it was read)."""
    at = {c: k for k, c in enumerate(header)}
    width = len(header)
    names = [at[c] for c in header if c.startswith("field.name") and c[10:].isdigit()]
    stamp = at.get("field.header.stamp")
    joints = robot.joint_names
    has_v = all(f"field.velocity{k}" in at for k in range(len(names)))
    if not all(f"field.effort{k}" in at for k in range(len(names))):
        raise ConfigError(
            f"{where}: the JointState messages carry no effort (field.effort<k>): nothing to "
            "identify the mechanics from"
        )
    out, dropped, orders = [], 0, {}
    for line, text in rows:
        cells = [c.strip() for c in text.split(",")]
        if len(cells) != width:
            dropped += 1
            continue
        key = tuple(cells[k] for k in names)
        if key not in orders:
            inside = [j for j in joints if j in key]
            if inside and len(inside) < len(joints):
                missing = ", ".join(j for j in joints if j not in key)
                raise ConfigError(
                    f"{where}: line {line}: the message names {', '.join(inside)} but not "
                    f"{missing} of {robot.name}'s joints"
                )
            orders[key] = [key.index(j) for j in joints] if inside else None
        order = orders[key]
        if order is None:
            dropped += 1
            continue
        t = cells[stamp] if stamp is not None and cells[stamp] not in ("", "0") else cells[0]
        row = [t, *(cells[at[f"field.position{k}"]] for k in order)]
        if has_v:
            row += [cells[at[f"field.velocity{k}"]] for k in order]
        row += [cells[at[f"field.effort{k}"]] for k in order]
        out.append((line, ",".join(row)))
    if not out:
        raise ConfigError(f"{where}: no message names {robot.name}'s joints ({dropped} rows)")
    new = ["t", *(f"q_{j}" for j in joints)]
    if has_v:
        new += [f"qd_{j}" for j in joints]
    new += [f"effort_{j}" for j in joints]
    note = (
        "a `rostopic echo -p` CSV of sensor_msgs/JointState: field.header.stamp (%time where "
        "0) [ns] → t, field.position/velocity/effort<k> → q_/qd_/effort_ of the joint "
        f"field.name<k> names{'' if has_v else ' (no velocities)'}"
        + (f"; {dropped} rows of other messages dropped" if dropped else "")
    )
    return new, out, note


def _plotjuggler_rows(header: list[str], rows, robot, where: str):
    """PlotJuggler's CSV export of a ``sensor_msgs/JointState`` topic (``__time`` [s], then a
    column per series, ``<topic>/<joint>/position``, ``/velocity``, ``/effort``; a row per
    instant of any exported series, its cells empty where a series has no sample then) as
    rledctl's columns: ``t``, ``q_``, ``qd_`` (when the topic carries velocities),
    ``effort_`` of the robot's joints from the one topic that names them all. Rows where any
    of those cells is empty (another topic's sample) are dropped and counted. Refused, one
    line: no topic with every joint's position (naming the joints missing), several (naming
    them: export one), no effort series. Returns (the header, the rows as (line, text), the
    note of how it was read)."""
    at = {c: k for k, c in enumerate(header)}
    joints = robot.joint_names
    topics: dict[str, set[str]] = {}
    for c in header:
        for j in joints:
            if c.endswith(f"/{j}/position"):
                topics.setdefault(c[: -len(f"/{j}/position")], set()).add(j)
    whole = sorted(t for t, named in topics.items() if len(named) == len(joints))
    if not whole:
        seen = set().union(*topics.values()) if topics else set()
        missing = ", ".join(j for j in joints if j not in seen)
        raise ConfigError(
            f"{where}: a PlotJuggler CSV with no <topic>/<joint>/position series for "
            f"{missing} of {robot.name}'s joints"
        )
    if len(whole) > 1:
        raise ConfigError(
            f"{where}: a PlotJuggler CSV with {len(whole)} topics naming {robot.name}'s joints "
            f"({', '.join(whole)}): export the one to identify from"
        )
    (topic,) = whole
    if not all(f"{topic}/{j}/effort" in at for j in joints):
        raise ConfigError(
            f"{where}: the PlotJuggler CSV's {topic} has no effort series "
            f"({topic}/<joint>/effort): nothing to identify the mechanics from"
        )
    has_v = all(f"{topic}/{j}/velocity" in at for j in joints)
    fields = ["position", *(["velocity"] if has_v else []), "effort"]
    take = [at["__time"], *(at[f"{topic}/{j}/{f}"] for f in fields for j in joints)]
    width = len(header)
    out, dropped = [], 0
    for line, text in rows:
        cells = [c.strip() for c in text.split(",")]
        if len(cells) != width:
            raise ConfigError(f"{where}: line {line}: {len(cells)} values, the header has {width}")
        row = [cells[k] for k in take]
        if not all(row):
            dropped += 1
            continue
        out.append((line, ",".join(row)))
    if not out:
        raise ConfigError(f"{where}: no row has every series of {topic} ({dropped} rows)")
    new = ["t", *(f"{p}_{j}" for p in ("q", *(["qd"] if has_v else []), "effort") for j in joints)]
    ours = "/".join(["q_", *(["qd_"] if has_v else []), "effort_"])
    note = (
        f"a PlotJuggler CSV of {topic} (sensor_msgs/JointState): __time [s] → t, "
        f"{topic}/<joint>/{'/'.join(fields)} → {ours}"
        + (f"; {dropped} rows of other series dropped" if dropped else "")
    )
    return new, out, note


def _rtde_header(header: list[str], robot, where: str) -> tuple[list[str], str | None]:
    """A Universal Robots RTDE recording's header (:data:`RTDE_FIELDS`: ``timestamp``,
    ``actual_q_0`` …) renamed to rledctl's columns (``t``, ``q_<joint>`` …, joint k the
    robot's k-th actuated joint), and a line saying so; the header unchanged (and None) when
    it has rledctl's own ``t`` and ``q_<joint>`` columns or is not such a recording. The
    recording must have exactly one ``actual_q_<k>`` per actuated joint: another count is
    another arm, or joints the scenario locks (refused, naming both counts)."""
    joints = robot.joint_names
    if "t" in header or "timestamp" not in header or "actual_q_0" not in header:
        return header, None
    count = sum(1 for c in header if c.startswith("actual_q_") and c[9:].isdigit())
    if count != len(joints):
        raise ConfigError(
            f"{where}: an RTDE recording with {count} joints (actual_q_0 … "
            f"actual_q_{count - 1}) for {robot.name}'s {len(joints)} actuated joints "
            f"({', '.join(joints)})"
        )
    rename = {"timestamp": "t"}
    for name, quantity in RTDE_FIELDS.items():
        for k, joint in enumerate(joints):
            rename[f"{name}_{k}"] = f"{quantity}_{joint}"
    read = [f for f in RTDE_FIELDS if f"{f}_0" in header]
    note = (
        f"a Universal Robots RTDE recording: timestamp → t, {', '.join(f'{f}_k' for f in read)}"
        f" → {', '.join(RTDE_FIELDS[f] + '_<joint k>' for f in read)}, joint k = "
        f"{', '.join(f'{k}: {j}' for k, j in enumerate(joints))}"
    )
    return [rename.get(c, c) for c in header], note


def _header_columns(
    header: list[str], robot, where: str, effort: EffortSpec, mechanics_only: bool
) -> tuple[set[str], dict[str, list[str]]]:
    """The columns the log needs and where each quantity is (``{"q", "effort", "u", "qd"}``
    → the columns in joint order; ``u`` and ``qd`` only when every joint has one); a
    ConfigError naming what is missing or doubled, one line."""
    seen = set()
    for c in header:
        if c in seen:
            raise ConfigError(f"{where}: column {c} appears twice in the header")
        seen.add(c)
    joints = robot.joint_names
    need = log_columns(joints)
    generic = all(f"effort_{j}" in seen for j in joints)
    if not mechanics_only and effort.kind == "current" and not generic:
        missing = [c for c in need if c not in seen]
        if any(not c.startswith("u_") for c in missing):
            _missing(missing, seen, robot, where, need)
    if "t" not in seen or not all(f"q_{j}" in seen for j in joints):
        missing = [c for c in ["t"] + [f"q_{j}" for j in joints] if c not in seen]
        return _missing(missing, seen, robot, where, need), {}
    prefix = {"current": "I", "torque": "tau"}[effort.kind]
    columns: dict[str, list[str]] = {"q": [f"q_{j}" for j in joints]}
    for p in (prefix, "effort"):
        if all(f"{p}_{j}" in seen for j in joints):
            columns["effort"] = [f"{p}_{j}" for j in joints]
            break
    else:
        have = "torque (tau_)" if prefix == "I" and any(c.startswith("tau_") for c in seen) else ""
        if not have and prefix == "tau" and any(c.startswith("I_") for c in seen):
            have = "current (I_)"
        hint = f"; the log has {have} columns: declare the effort's kind" if have else ""
        miss = [f"{prefix}_{j}" for j in joints if f"{prefix}_{j}" not in seen]
        raise ConfigError(
            f"{where}: no {effort.kind} column for joint(s) "
            f"{', '.join(m.split('_', 1)[1] for m in miss[:6])} ({prefix}_<joint> or "
            f"effort_<joint>, {EFFORT_KINDS[effort.kind]}){hint}"
        )
    if all(f"u_{j}" in seen for j in joints):
        columns["u"] = [f"u_{j}" for j in joints]
    elif not mechanics_only:
        miss = [f"u_{j}" for j in joints if f"u_{j}" not in seen]
        raise ConfigError(
            f"{where}: missing column(s) {', '.join(miss[:6])}{' ...' if len(miss) > 6 else ''}"
            " (the voltages the electrics of eq. (2) are identified from; a log without "
            "them: identify the mechanics alone, --mechanics-only)"
        )
    if all(f"qd_{j}" in seen for j in joints):
        columns["qd"] = [f"qd_{j}" for j in joints]
    names = {"t", *(c for cols in columns.values() for c in cols)}
    return names, columns


def _missing(missing, seen, robot, where, need):
    """The one-line error of a header without t or some q_<joint>."""
    if missing:
        joints = [j for j in robot.joint_names if any(c.endswith(f"_{j}") for c in missing)]
        unknown = sorted(
            c
            for c in seen - set(need)
            if c.split("_", 1)[0] in QUANTITIES and not c.startswith(("q_des_", "I_des_"))
        )
        hint = f"; columns not of {robot.name}'s joints: {', '.join(unknown)}" if unknown else ""
        what = "t" if "t" in missing else f"joint(s) {', '.join(joints)}"
        raise ConfigError(
            f"{where}: missing column(s) {', '.join(missing[:6])}"
            f"{' ...' if len(missing) > 6 else ''} ({what}; the header needs t and "
            f"q_/I_/u_<joint> for every joint of {robot.name}){hint}"
        )
    return set(need)  # pragma: no cover


def _numbers(rows: list[tuple[int, str]], width: int, where: str) -> np.ndarray:
    """The data rows (line number, text) as floats (rows × width): NumPy's parser, and on
    failure a row-by-row pass for a ConfigError naming the line and the value."""
    import io

    try:
        data = np.loadtxt(io.StringIO("\n".join(s for _, s in rows)), delimiter=",", ndmin=2)
        if data.shape[1] == width:
            return data
    except ValueError:
        pass
    for lineno, text in rows:
        cells = text.split(",")
        if len(cells) != width:
            raise ConfigError(
                f"{where}: line {lineno}: {len(cells)} values, the header has {width}"
            )
        for c in cells:
            if not _is_float(c):
                raise ConfigError(f"{where}: line {lineno}: {c.strip()!r} is not a number")
        if any(not c.strip() for c in cells):
            k = next(k for k, c in enumerate(cells) if not c.strip())
            raise ConfigError(f"{where}: line {lineno}: value {k + 1} is empty")
    raise ConfigError(f"{where}: unreadable data rows")  # pragma: no cover


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return not text.strip()
    return True


def _check_units(log: JointLog, robot, actuators) -> None:
    """Positions, velocities, currents and voltages against what the hardware allows."""
    where = log.source
    deg = 180.0 / math.pi
    lo, hi = np.asarray(robot.q_lower, float), np.asarray(robot.q_upper, float)
    types = robot.joint_types
    q_dot = np.diff(log.q, axis=0) / np.diff(log.t)[:, None]
    v_lim = np.asarray(robot.velocity_limit, float)
    for i, j in enumerate(log.joint_names):
        qi = log.q[:, i]
        unit = "m" if types[i] == "prismatic" else "rad"
        if np.isfinite(lo[i]) and np.isfinite(hi[i]):
            slack = 0.05 * (hi[i] - lo[i]) + (1e-3 if unit == "m" else 0.02)
            below, above = qi.min() < lo[i] - slack, qi.max() > hi[i] + slack
            if below or above:
                # the unit that puts the motion inside the limits: degrees, or mm (prismatic)
                factor, named = (
                    (1e3, "mm? positions must be in m")
                    if unit == "m"
                    else (
                        deg,
                        "degrees? positions must be in rad",
                    )
                )
                fits = qi.min() / factor >= lo[i] - slack and qi.max() / factor <= hi[i] + slack
                cause = named if fits else "wrong joint or unit?"
                raise ConfigError(
                    f"{where}: joint '{j}': q spans [{qi.min():.4g}, {qi.max():.4g}] {unit}, "
                    f"beyond its limits [{lo[i]:.4g}, {hi[i]:.4g}] ({cause})"
                )
        v_max = float(np.percentile(np.abs(q_dot[:, i]), 99)) if q_dot.size else 0.0
        if np.isfinite(v_lim[i]) and v_lim[i] > 0 and v_max > UNIT_FACTOR * v_lim[i]:
            hint = "degrees? positions must be in rad" if unit == "rad" else "wrong unit?"
            raise ConfigError(
                f"{where}: joint '{j}': |q̇| reaches {v_max:.4g} {unit}/s, "
                f"{v_max / v_lim[i]:.3g}× its URDF velocity limit {v_lim[i]:.4g} ({hint})"
            )
    if actuators is None:
        return
    R0 = np.asarray(actuators.R0, float)
    u_lim = np.asarray(actuators.voltage_limit, float)
    i_lim = np.asarray(actuators.current_limit, float)
    u_abs = np.max(np.abs(log.u), axis=0) if log.u is not None else np.zeros(log.n)
    i_abs = np.max(np.abs(log.I), axis=0)
    for i, j in enumerate(log.joint_names):
        if log.u is not None and np.isfinite(u_lim[i]) and u_abs[i] > UNIT_FACTOR * u_lim[i]:
            raise ConfigError(
                f"{where}: joint '{j}': |u| reaches {u_abs[i]:.4g} V, {u_abs[i] / u_lim[i]:.3g}× "
                f"its voltage limit {u_lim[i]:.4g} V (mV? voltages must be in V)"
            )
        if np.isfinite(i_lim[i]):
            bound, what = i_lim[i], f"its current_limit {i_lim[i]:.4g} A"
        elif np.isfinite(u_lim[i]):
            bound = u_lim[i] / R0[i]
            what = f"its stall current voltage_limit/R0 = {bound:.4g} A"
        else:
            bound = max(u_abs[i], 1e-12) / R0[i]
            what = f"the largest logged |u|/R0 = {bound:.4g} A"
        if i_abs[i] > UNIT_FACTOR * bound:
            raise ConfigError(
                f"{where}: joint '{j}': |I| reaches {i_abs[i]:.4g} A, "
                f"{i_abs[i] / bound:.3g}× {what} (mA? currents must be in A)"
            )
