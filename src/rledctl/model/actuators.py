"""Actuators: one DC motor per actuated joint, true (plant) and nominal (controller) values.

The electrical subsystem of eq. (2), ``L İ + R I + K_e q̇ = u``, and the torque ``K_N I`` and
rotor inertia ``J`` of eq. (1) are diagonal, one entry per joint, all on the joint side. The
controller knows only L0, R0, Ke0 and the bounds δ1, δ2, δ3 of eq. (16).

YAML format::

    # configs/two_link_actuators.yaml
    delta_margin: 1.5          # optional: δ_i = margin · max|true − nominal| when `delta` is absent (default 1.5; must be ≥ 1)
    delta: {L: 2.0e-4, R: 0.3, Ke: 0.1}   # optional explicit bounds δ1, δ2, δ3 of eq. (16)
    joints:
      joint1:
        L: 1.0e-3            # true armature inductance [H]
        R: 1.0               # true armature resistance [Ω]
        KN: 1.0              # true torque constant, joint side [N·m/A]
        Ke: 1.0              # true back-EMF constant, joint side [V·s/rad]; default = KN (SI, ideal motor)
        J: 0.05              # rotor inertia reflected to the joint [kg·m²]
        voltage_limit: 48    # optional [V]
        current_limit: 12    # optional: the drive's peak current rating [A] (checked, not enforced)
        nominal: {L: 0.9e-3, R: 1.1, Ke: 0.95}   # controller's L0, R0, Ke0 (and optional KN, J); each defaults to the true value
      joint2:
        # alternatively a motor behind a gear: KN = Kt·N, Ke = Kb·N (Kb defaults to Kt), J = Jm·N² (+ J_gear if given)
        motor: {Kt: 0.05, Kb: 0.05, rotor_inertia: 2.0e-5, gear_ratio: 50}
        L: 1.0e-3
        R: 1.0

``delta`` may give only some of L, R, Ke; the others are derived with ``delta_margin``.
Numbers may also be written as strings (``"1e-3"``: PyYAML reads ``1e-3`` without a dot as a
string). Every bad value raises one :class:`~rledctl.errors.ConfigError` line naming the
file, the joint and the field.
"""  # noqa: E501

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError
from pydantic_core import PydanticCustomError

from rledctl import yamlio
from rledctl.errors import ConfigError
from rledctl.model.robot import RobotModel

__all__ = ["ActuatorSet", "load_actuators"]

_ARRAYS = (
    "L",
    "R",
    "Ke",
    "KN",
    "J",
    "voltage_limit",
    "current_limit",
    "L0",
    "R0",
    "Ke0",
    "KN0",
    "J0",
)
_LIMITS = ("voltage_limit", "current_limit")  # np.inf where none is given


@dataclass(frozen=True, eq=False)
class ActuatorSet:
    """Per-joint motor data of an RLED arm: the plant's true values and the controller's nominal."""

    joint_names: tuple[str, ...]
    """Actuated joint names, in the robot's order; every array below is indexed like this."""
    L: np.ndarray
    """True armature inductance L of eq. (2), diagonal entries [H]."""
    R: np.ndarray
    """True armature resistance R of eq. (2), diagonal entries [Ω]."""
    Ke: np.ndarray
    """True back-EMF constant K_e of eq. (2), joint side [V·s/rad]."""
    KN: np.ndarray
    """True torque constant K_N of eq. (1), joint side [N·m/A]."""
    J: np.ndarray
    """Rotor inertia J of eq. (1) reflected to the joint side [kg·m²]."""
    voltage_limit: np.ndarray
    """Voltage limit |u_i| [V]; ``np.inf`` where none is given."""
    current_limit: np.ndarray
    """Peak current rating |I_i| of the motor and its drive [A]; ``np.inf`` where none is
    given. Checked (``rledctl check``, ``rledctl simulate``, ``rledctl tune``'s candidates),
    not enforced by the plant."""
    L0: np.ndarray
    """Nominal inductance L0 known to the controller, eq. (16) [H]."""
    R0: np.ndarray
    """Nominal resistance R0 known to the controller, eq. (16) [Ω]."""
    Ke0: np.ndarray
    """Nominal back-EMF constant K_e0 known to the controller, eq. (16) [V·s/rad]."""
    KN0: np.ndarray
    """Nominal torque constant K_N0 (controller's model of eq. (1)) [N·m/A]."""
    J0: np.ndarray
    """Nominal rotor inertia J0, joint side (controller's model of eq. (1)) [kg·m²]."""
    delta: np.ndarray
    """Bounds (δ1, δ2, δ3) of eq. (16): ||L−L0|| ≤ δ1 [H], ||R−R0|| ≤ δ2 [Ω], ||Ke−Ke0|| ≤ δ3
    [V·s/rad]."""
    source: str = field(default="<dict>")
    """The file the set was loaded from, or ``"<dict>"``."""

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        for name in (*_ARRAYS, "delta"):
            a = np.array(getattr(self, name), dtype=float).reshape(-1).copy()
            if a.shape != ((3,) if name == "delta" else (n,)):
                raise ConfigError(
                    f"{self.source}: field '{name}': expected {n} values, got {a.size}"
                )
            ok = np.all(a >= 0.0) if name == "delta" else np.all(a > 0.0)
            if not ok or (name not in _LIMITS and not np.all(np.isfinite(a))):
                op = ">= 0" if name == "delta" else "> 0"
                raise ConfigError(
                    f"{self.source}: field '{name}': must be finite and {op}, got {a}"
                )
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_names)

    def over_current_limit(self, peak_current, time_over=None) -> list[str]:
        """One line per joint whose peak |I| [A] (n,) exceeds its ``current_limit``, with the
        time [s] (n,) it spent above it when ``time_over`` is given."""
        peak = np.asarray(peak_current, float)
        out = []
        rating = self.current_limit
        for i in np.flatnonzero(np.isfinite(rating) & (peak > rating)):
            line = (
                f"joint '{self.joint_names[i]}': peak |I| = {peak[i]:.3g} A exceeds its "
                f"current_limit {rating[i]:.3g} A ({peak[i] / rating[i]:.2g}×)"
            )
            if time_over is not None:
                line += f" for {float(time_over[i]):.3g} s"
            out.append(line)
        return out

    def true_deviation(self) -> np.ndarray:
        """(max|L−L0|, max|R−R0|, max|Ke−Ke0|): the smallest δ of eq. (16) that holds."""
        pairs = ((self.L, self.L0), (self.R, self.R0), (self.Ke, self.Ke0))
        return np.array([float(np.max(np.abs(t - n), initial=0.0)) for t, n in pairs])

    def nominal(self) -> ActuatorSet:
        """The set the controller believes: true values replaced by the nominal ones."""
        return replace(self, L=self.L0, R=self.R0, Ke=self.Ke0, KN=self.KN0, J=self.J0)

    def with_true(
        self,
        L: Any = None,
        R: Any = None,
        Ke: Any = None,
        KN: Any = None,
        J: Any = None,
        L_scale: Any = None,
        R_scale: Any = None,
        Ke_scale: Any = None,
        KN_scale: Any = None,
    ) -> ActuatorSet:
        """A copy with the plant's true values replaced (scalar or (n,)) or scaled.

        ``*_scale`` multiplies the current true value (not the nominal). Nominal values and
        ``delta`` are unchanged. Giving a value and its scale together is an error.
        """
        values = {"L": L, "R": R, "Ke": Ke, "KN": KN, "J": J}
        scales = {"L": L_scale, "R": R_scale, "Ke": Ke_scale, "KN": KN_scale}
        changes: dict[str, np.ndarray] = {}
        for name, value in values.items():
            scale = scales.get(name)
            if value is not None and scale is not None:
                raise ConfigError(f"with_true: give {name} or {name}_scale, not both")
            if value is not None:
                changes[name] = np.broadcast_to(np.asarray(value, dtype=float), (self.n,))
            elif scale is not None:
                changes[name] = getattr(self, name) * np.asarray(scale, dtype=float)
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain YAML-ready data (direct KN/J form, explicit delta) that :meth:`from_dict` reads."""
        joints: dict[str, Any] = {}
        for i, name in enumerate(self.joint_names):
            j = {k: float(getattr(self, k)[i]) for k in ("L", "R", "KN", "Ke", "J")}
            for limit in _LIMITS:
                if np.isfinite(getattr(self, limit)[i]):
                    j[limit] = float(getattr(self, limit)[i])
            j["nominal"] = {
                k: float(getattr(self, k + "0")[i]) for k in ("L", "R", "Ke", "KN", "J")
            }
            joints[name] = j
        delta = dict(zip(("L", "R", "Ke"), (float(d) for d in self.delta), strict=True))
        return {"delta": delta, "joints": joints}

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], robot: RobotModel, source: str = "<dict>"
    ) -> ActuatorSet:
        """Validate ``data`` (the YAML format above) against ``robot``'s actuated joints."""
        if not isinstance(data, Mapping):
            got = "empty document" if data is None else type(data).__name__
            raise ConfigError(f"{source}: top level must be a mapping (got {got})")
        try:
            spec = _FileSpec.model_validate(dict(data))
        except ValidationError as exc:
            raise ConfigError(f"{source}: {_describe(exc)}") from None
        return _build(spec, robot, source)


def load_actuators(path: str | Path, robot: RobotModel) -> ActuatorSet:
    """Read an actuator YAML file (format in the module docstring) for ``robot``.

    The file is read by :func:`rledctl.yamlio.read_yaml` (at most 1 MB, UTF-8, no alias
    bombs; a joint or field written twice is an error). Raises :class:`ConfigError`: one
    line naming the file (and the joint and field where there is one).
    """
    data = yamlio.read_yaml(path, "file")
    return ActuatorSet.from_dict(data, robot, source=str(path))


# ---------------------------------------------------------------------------- helpers


def _fail(msg: str) -> PydanticCustomError:
    return PydanticCustomError("rled", "{msg}", {"msg": msg})


def _number(v: Any, positive: bool) -> float:
    """A finite float from an int, float or numeric string; > 0 (or >= 0), else a clear error."""
    try:
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise ValueError
        x = float(v)
    except (ValueError, OverflowError):
        raise _fail(f"expected a number, got {yamlio.excerpt(v)}") from None
    if not math.isfinite(x):
        raise _fail(f"must be a finite number (got {x})")
    if (x <= 0.0) if positive else (x < 0.0):
        raise _fail(f"must be {'> 0' if positive else '>= 0'} (got {x})")
    return x


_Pos = Annotated[float, BeforeValidator(lambda v: _number(v, True))]
_NonNeg = Annotated[float, BeforeValidator(lambda v: _number(v, False))]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _NominalSpec(_Spec):
    L: _Pos | None = None
    R: _Pos | None = None
    Ke: _Pos | None = None
    KN: _Pos | None = None
    J: _Pos | None = None


class _MotorSpec(_Spec):
    Kt: _Pos
    Kb: _Pos | None = None
    rotor_inertia: _Pos
    gear_ratio: _Pos
    J_gear: _NonNeg = 0.0


class _JointSpec(_Spec):
    L: _Pos
    R: _Pos
    KN: _Pos | None = None
    Ke: _Pos | None = None
    J: _Pos | None = None
    voltage_limit: _Pos | None = None
    current_limit: _Pos | None = None
    motor: _MotorSpec | None = None
    nominal: _NominalSpec = _NominalSpec()


class _DeltaSpec(_Spec):
    L: _NonNeg | None = None
    R: _NonNeg | None = None
    Ke: _NonNeg | None = None


class _FileSpec(_Spec):
    delta_margin: _Pos = 1.5
    delta: _DeltaSpec = _DeltaSpec()
    joints: dict[str, _JointSpec]


def _describe(exc: ValidationError) -> str:
    """The first pydantic error as ``joint 'x': field 'y': message`` (+ count of the others)."""
    # a misspelt field shows as "unknown" and as "missing": name the unknown one first
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    err = errors[0]
    loc = [str(x) for x in err["loc"] if x != "[key]"]
    where = ""
    if len(loc) >= 2 and loc[0] == "joints":
        where, loc = f"joint '{loc[1]}': ", loc[2:]
    kind = err["type"]
    if kind == "extra_forbidden":
        msg = f"unknown field '{'.'.join(loc)}'"
    else:
        field_part = f"field '{'.'.join(loc)}': " if loc else ""
        if kind == "missing":
            text = "required field is missing"
        elif kind in ("model_type", "dict_type"):
            text = f"expected a mapping, got {yamlio.excerpt(err['input'])}"
        elif kind == "rled":
            text = err["ctx"]["msg"]
        else:
            text = err["msg"]
        msg = field_part + text
    more = f" (and {len(errors) - 1} more error(s))" if len(errors) > 1 else ""
    return where + msg + more


def _build(spec: _FileSpec, robot: RobotModel, source: str) -> ActuatorSet:
    names = tuple(robot.joint_names)
    for name in spec.joints:
        if name not in names:
            actuated = ", ".join(names)
            raise ConfigError(
                f"{source}: joint '{name}': not an actuated joint of {robot.name} "
                f"(actuated: {actuated})"
            )
    missing = [n for n in names if n not in spec.joints]
    if missing:
        raise ConfigError(f"{source}: missing joints: {', '.join(missing)}")
    if spec.delta_margin < 1.0:
        raise ConfigError(f"{source}: field 'delta_margin': must be >= 1 (got {spec.delta_margin})")
    cols: dict[str, list[float]] = {k: [] for k in _ARRAYS}
    for name in names:
        j = spec.joints[name]
        direct = [k for k in ("KN", "J", "Ke") if getattr(j, k) is not None]
        if j.motor is not None:
            if direct:
                raise ConfigError(
                    f"{source}: joint '{name}': field 'motor': conflicts with "
                    f"{', '.join(direct)} (give either KN and J [and Ke] or motor:, not both)"
                )
            m = j.motor
            N = m.gear_ratio
            KN, Ke = m.Kt * N, (m.Kb if m.Kb is not None else m.Kt) * N
            J = m.rotor_inertia * N**2 + m.J_gear
        else:
            for k in ("KN", "J"):
                if getattr(j, k) is None:
                    raise ConfigError(
                        f"{source}: joint '{name}': field '{k}': required field is missing "
                        f"(give KN and J [and Ke], or motor:)"
                    )
            KN, J = float(j.KN or 0.0), float(j.J or 0.0)
            Ke = j.Ke if j.Ke is not None else KN
        true = {"L": j.L, "R": j.R, "Ke": Ke, "KN": KN, "J": J}
        for k, v in true.items():
            cols[k].append(v)
            nom = getattr(j.nominal, k)
            cols[k + "0"].append(v if nom is None else nom)
        for limit in _LIMITS:
            value = getattr(j, limit)
            cols[limit].append(np.inf if value is None else value)
    arrays = {k: np.array(v, dtype=float) for k, v in cols.items()}
    delta = []
    for k in ("L", "R", "Ke"):
        given = getattr(spec.delta, k)
        dev = float(np.max(np.abs(arrays[k] - arrays[k + "0"])))
        delta.append(given if given is not None else spec.delta_margin * dev)
    return ActuatorSet(joint_names=names, delta=np.array(delta), source=source, **arrays)
