"""The RLED plant of eqs. (1)–(2): the truth the simulator integrates.

    (D(q) + J) q̈ + B(q, q̇) q̇ + G(q) = K_N I − τ_f(q̇)        (1)
    L İ + R I + K_e q̇ = u                                      (2)

q̈ comes from Pinocchio's ABA on the plant's own model (``model.armature = J``), which
may differ from the controller's nominal model: inertial parameters scaled, a payload
added at a frame, electrical values set apart from nominal (through the ActuatorSet),
and joint friction τ_f (viscous, Coulomb — asymmetric —, Stribeck, an offset:
:mod:`rledctl.model.friction`; a scenario's plant takes the URDF's ``<dynamics damping
friction>`` by default: :class:`FrictionOrigin` records where the numbers came from).
The plant knows nothing of the loop that drives it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from rledctl.errors import ConfigError
from rledctl.model.actuators import ActuatorSet
from rledctl.model.friction import JointFriction, friction_torque
from rledctl.model.robot import RobotModel
from rledctl.ops import NUMPY, Ops

__all__ = [
    "FRICTION_FIELDS",
    "FrictionOrigin",
    "Payload",
    "PlantDeviations",
    "RLEDPlant",
    "plant_model",
    "rled_residual",
    "rled_rhs",
]


@dataclass(frozen=True)
class Payload:
    """A solid sphere rigidly attached at a frame of the robot.

    Attributes:
        mass: payload mass [kg].
        frame: name of a frame of the robot (a link or a URDF frame).
        offset: (3,) centre of mass in that frame [m].
        radius: sphere radius for its rotational inertia [m] (0 = point mass).
    """

    mass: float
    frame: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0


@dataclass(frozen=True)
class FrictionOrigin:
    """Where the plant's friction τ_f = b·q̇ + c·tanh(q̇/ε_f) came from, for the run's info
    and ``rledctl check`` (the scenario build fills it, :mod:`rledctl.sim.scenario_build`).

    Attributes:
        viscous, coulomb: per part, ``"urdf"`` (the URDF's ``<dynamics damping>``,
            ``<dynamics friction>``), ``"scenario"`` (``plant.friction.viscous`` /
            ``.coulomb``) or ``"none"`` (zero).
        urdf_damping, urdf_friction: (n,) what the URDF says, b [N·m·s/rad] and c [N·m]
            (0 where absent), whether simulated or not.
        from_urdf: False when the URDF's values were dropped (``plant.friction.from_urdf:
            false``, ``--no-urdf-friction``).
    """

    viscous: str
    coulomb: str
    urdf_damping: tuple[float, ...]
    urdf_friction: tuple[float, ...]
    from_urdf: bool = True

    def dropped(self) -> bool:
        """Whether the URDF gives damping or friction that the plant does not simulate."""
        return not self.from_urdf and any(
            v != 0.0 for v in (*self.urdf_damping, *self.urdf_friction)
        )


#: A :class:`~rledctl.model.friction.JointFriction` field → the :class:`PlantDeviations` field
#: that holds it.
FRICTION_FIELDS = {
    "viscous": "viscous_friction",
    "coulomb": "coulomb_friction",
    "coulomb_negative": "coulomb_negative",
    "stribeck": "stribeck",
    "stribeck_velocity": "stribeck_velocity",
    "offset": "friction_offset",
}


@dataclass(frozen=True)
class PlantDeviations:
    """How the plant differs from the nominal robot (the controller's model).

    Attributes:
        inertia_scale: factor on every body's inertial parameters (mass, first and
            second moments), or a per-body sequence (length n).
        payloads: payloads attached to the plant.
        viscous_friction: (n,) b of τ_f = b·q̇ + ... [N·m·s/rad] (:mod:`rledctl.model.friction`).
        coulomb_friction: (n,) c⁺, the Coulomb level for q̇ > 0 (both directions unless
            ``coulomb_negative``) [N·m], regularised as tanh(q̇/ε_f), ε_f =
            ``coulomb_smoothing`` [rad/s] (a number or (n,)).
        coulomb_negative: (n,) c⁻, the Coulomb level for q̇ < 0 [N·m] (asymmetric Coulomb).
        stribeck, stribeck_velocity: (n,) the static excess Δ [N·m] and its velocity v_s
            [rad/s] (the Stribeck term Δ·e^{−(q̇/v_s)²}·tanh(q̇/ε_f)).
        friction_offset: (n,) a constant τ_0 [N·m].
        friction_origin: where the friction came from (None: given here directly).
    """

    inertia_scale: float | Sequence[float] = 1.0
    payloads: tuple[Payload, ...] = ()
    viscous_friction: Sequence[float] | None = None
    coulomb_friction: Sequence[float] | None = None
    coulomb_smoothing: float | Sequence[float] = 1e-3
    friction_origin: FrictionOrigin | None = None
    coulomb_negative: Sequence[float] | None = None
    stribeck: Sequence[float] | None = None
    stribeck_velocity: Sequence[float] | None = None
    friction_offset: Sequence[float] | None = None

    def joint_friction(self, n: int, where: str = "plant") -> JointFriction:
        """Its friction as a :class:`~rledctl.model.friction.JointFriction` of n joints
        (validated: a bad value is one line naming ``where`` and the field)."""
        fields = {f: getattr(self, dev) for f, dev in FRICTION_FIELDS.items()}
        return JointFriction.build(n, where=where, **fields)

    @staticmethod
    def friction_fields(friction: JointFriction) -> dict[str, np.ndarray]:
        """The deviations' friction fields holding ``friction`` (``PlantDeviations(**…)``
        simulates it: the inverse of :meth:`joint_friction`)."""
        return {dev: getattr(friction, f) for f, dev in FRICTION_FIELDS.items()}


@dataclass(eq=False)
class RLEDPlant:
    """The rigid-link electrically-driven arm, eqs. (1)–(2).

    Args:
        robot: the nominal robot (its kinematics are the plant's).
        actuators: the motors; the plant uses their *true* L, R, Ke, KN, J.
        deviations: inertial deviations, payloads and friction of the plant.

    Attributes:
        model: the plant's ``pin.Model`` (deviations applied, ``armature = J``).
        n: number of joints; the state is x = (q, q̇, I) of size 3n.
    """

    robot: RobotModel
    actuators: ActuatorSet
    deviations: PlantDeviations = field(default_factory=PlantDeviations)
    model: pin.Model = field(init=False)

    def __post_init__(self) -> None:
        if self.deviations is None:
            self.deviations = PlantDeviations()
        if tuple(self.actuators.joint_names) != tuple(self.robot.joint_names):
            raise ConfigError(
                f"actuators are for joints {self.actuators.joint_names}, "
                f"robot has {self.robot.joint_names}"
            )
        self.model = plant_model(self.robot, self.deviations)
        self.model.armature = np.asarray(self.actuators.J, float).copy()
        self._data = self.model.createData()
        n = self.n
        dev = self.deviations
        self.friction_model = dev.joint_friction(n)
        self._friction = self.friction_model.any()
        eps = np.asarray(dev.coulomb_smoothing, float)
        if eps.size not in (1, n) or not np.all(np.isfinite(eps)) or np.any(eps <= 0):
            raise ConfigError(
                f"plant.coulomb_smoothing must be > 0 [rad/s], one value or {n} "
                f"(got {eps.tolist()})"
            )
        self._p = self.parameters()
        self._continuous = any(t == "continuous" for t in self.robot.joint_types)

    @property
    def n(self) -> int:
        return self.robot.n

    def parameters(self) -> dict[str, np.ndarray]:
        """The numbers of eqs. (1)–(2) besides the inertias: K_N [N·m/A], R [Ω],
        K_e [V·s/rad], 1/L [1/H], and the friction's b, c, ε_f when configured."""
        a = self.actuators
        out = {
            "KN": np.asarray(a.KN, float),
            "R": np.asarray(a.R, float),
            "Ke": np.asarray(a.Ke, float),
            "L_inv": 1.0 / np.asarray(a.L, float),
        }
        if self._friction:
            out.update(self.friction_model.plant_parameters(self.deviations.coulomb_smoothing))
        return out

    def inertial_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant's inertial parameters (10n,) in Pinocchio's order per body and its rotor
        inertias J (n,): the inputs of the parametric plant of the compiled loop."""
        from rledctl.symbolic.regressor import full_parameters

        theta = full_parameters(self.model, np.asarray(self.model.armature, float))
        return theta[: 10 * self.n], theta[10 * self.n :]

    def residual_function(self, P: np.ndarray) -> Callable:
        """N(x) of :func:`rled_residual` with NumPy and Pinocchio's ABA, for the exponential RK4
        whose linear part has the q̈-per-ampere block P (n, n) (``ExponentialRK4.matrix`` of
        its ``P`` coefficients)."""
        p = {**self._p, "P": np.asarray(P, float)}

        def residual(x: np.ndarray) -> np.ndarray:
            return rled_residual(NUMPY, x, self.aba, p)

        return residual

    def file_friction(self) -> JointFriction:
        """The robot file's ``<dynamics damping friction>`` as this plant takes them (zero
        when they were dropped): what ``uncertainty.friction``'s scales multiply — never the
        plant's own (sampled) values, which the controller's design must not see."""
        origin = self.deviations.friction_origin
        if origin is not None and not origin.from_urdf:
            return JointFriction.build(self.n)
        return JointFriction.build(
            self.n, viscous=self.robot.joint_damping, coulomb=self.robot.joint_friction
        )

    def friction(self, q_dot: np.ndarray) -> np.ndarray:
        """Unmodelled joint friction τ_f(q̇) [N·m] (zero unless configured)."""
        if not self._friction:
            return np.zeros_like(q_dot)
        return friction_torque(NUMPY, q_dot, self._p)

    def friction_summary(self) -> dict[str, Any]:
        """The friction this plant simulates and where it came from (JSON-able): ``viscous``
        b (n,) [N·m·s/rad], ``coulomb`` c (n,) [N·m], ``coulomb_smoothing`` ε_f [rad/s],
        ``origin`` {viscous, coulomb: "urdf" | "scenario" | "none"}, the URDF's
        ``urdf_damping``/``urdf_friction``, ``from_urdf``, ``message`` (one line) and
        ``dropped`` (one line when the URDF's damping or friction is not simulated, else
        None)."""
        b, c = self.friction_model.viscous, self.friction_model.coulomb
        origin = self.deviations.friction_origin
        why = "plant.friction.from_urdf: false / --no-urdf-friction"
        if origin is None:  # PlantDeviations given directly: the robot's URDF not consulted
            origin = FrictionOrigin(
                "scenario" if np.any(b) else "none",
                "scenario" if np.any(c) else "none",
                tuple(float(x) for x in self.robot.joint_damping),
                tuple(float(x) for x in self.robot.joint_friction),
                from_urdf=False,
            )
            why = "PlantDeviations given without a friction_origin"
        parts = []
        for what, values, where, urdf, tag in (
            ("viscous b", b, origin.viscous, origin.urdf_damping, "damping"),
            ("Coulomb c", c, origin.coulomb, origin.urdf_friction, "friction"),
        ):
            if where == "none":
                continue
            unit = "N·m·s/rad" if tag == "damping" else "N·m"
            text = f"{what} = {_numbers(values)} {unit}"
            if where == "urdf":
                text += f" (URDF <dynamics {tag}>)"
            else:
                text += " (scenario plant.friction)"
                if any(urdf) and not np.array_equal(values, urdf) and origin.from_urdf:
                    text += f", overriding the URDF's {_numbers(urdf)}"
            parts.append(text)
        f = self.friction_model
        if np.any(f.coulomb != f.coulomb_negative):
            parts.append(f"Coulomb for q̇ < 0 c⁻ = {_numbers(f.coulomb_negative)} N·m")
        if np.any(f.stribeck):
            parts.append(
                f"Stribeck excess {_numbers(f.stribeck)} N·m over "
                f"{_numbers(f.stribeck_velocity)} rad/s"
            )
        if np.any(f.offset):
            parts.append(f"offset τ_0 = {_numbers(f.offset)} N·m")
        if np.any(c) or np.any(f.stribeck):
            parts.append(
                f"Coulomb smoothing ε_f = {_numbers(self.deviations.coulomb_smoothing)} rad/s"
            )
        message = "plant friction: " + "; ".join(parts) if parts else "plant friction: none"
        dropped = None
        if origin.dropped():
            urdf = []
            if any(origin.urdf_damping):
                urdf.append(f"damping {_numbers(origin.urdf_damping)} N·m·s/rad")
            if any(origin.urdf_friction):
                urdf.append(f"friction {_numbers(origin.urdf_friction)} N·m")
            verb = "are" if len(urdf) > 1 else "is"
            dropped = f"the URDF's <dynamics> {' and '.join(urdf)} {verb} not simulated ({why})"
        return {
            "viscous": b.tolist(),
            "coulomb": c.tolist(),
            "coulomb_negative": f.coulomb_negative.tolist(),
            "stribeck": f.stribeck.tolist(),
            "stribeck_velocity": f.stribeck_velocity.tolist(),
            "offset": f.offset.tolist(),
            "coulomb_smoothing": _smoothing(self.deviations.coulomb_smoothing),
            "origin": {"viscous": origin.viscous, "coulomb": origin.coulomb},
            "urdf_damping": list(origin.urdf_damping),
            "urdf_friction": list(origin.urdf_friction),
            "from_urdf": bool(origin.from_urdf),
            "message": message,
            "dropped": dropped,
        }

    def over_effort_limit(self, t: np.ndarray, I: np.ndarray) -> list[dict[str, Any]]:
        """:meth:`effort_limit_records` of a log: the peak |K_N·I| [N·m] (true K_N) over the
        samples t (N,) [s], I (N, n) [A], and the time over the limit with each sample held
        until the next one (the last counts nothing). A run's own (``simulate``'s
        ``info["over_effort_limit"]``) counts every controller sample instead of the logged
        ones (:data:`rledctl.sim.loop.PEAKS`)."""
        t = np.asarray(t, float)
        I = np.asarray(I, float).reshape(len(t), self.n)
        if not len(t):
            return []
        torque = np.abs(I * np.asarray(self.actuators.KN, float))
        held = np.append(np.diff(t), 0.0)  # how long each logged sample stands for [s]
        limit = np.asarray(self.robot.effort_limit, float)
        time_over = np.array([np.sum(held[torque[:, i] > limit[i]]) for i in range(self.n)])
        return self.effort_limit_records(np.max(torque, axis=0), time_over)

    def effort_limit_records(self, peak_torque, time_over) -> list[dict[str, Any]]:
        """The joints whose peak motor torque |K_N·I| [N·m] (n,) exceeded the URDF's ``<limit
        effort>``: one record per joint, with ``joint``, ``effort_limit`` and ``peak_torque``
        [N·m], ``time_over`` [s] (from ``time_over`` (n,)) and ``message`` (one line). []
        when none did, or the URDF gives no effort limit."""
        peak = np.asarray(peak_torque, float)
        limit = np.asarray(self.robot.effort_limit, float)
        out = []
        for i in np.flatnonzero(np.isfinite(limit) & (limit > 0) & (peak > limit)):
            name = self.robot.joint_names[i]
            over = float(time_over[i])
            out.append(
                {
                    "joint": name,
                    "effort_limit": float(limit[i]),
                    "peak_torque": float(peak[i]),
                    "time_over": over,
                    "message": (
                        f"joint '{name}': |K_N·I| exceeded the URDF effort limit "
                        f"{limit[i]:.3g} N·m for {over:.3g} s (peak {peak[i]:.3g} N·m, "
                        f"{peak[i] / limit[i]:.2g}×)"
                    ),
                }
            )
        return out

    def aba(self, q: np.ndarray, q_dot: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = (D(q) + J)⁻¹(τ − B(q, q̇)q̇ − G(q)) [rad/s²] by Pinocchio's ABA (armature J)."""
        q_pin = self.robot.to_pin_q(q) if self._continuous else q
        return np.array(pin.aba(self.model, self._data, q_pin, q_dot, tau))

    def dynamics(
        self, q: np.ndarray, q_dot: np.ndarray, I: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q̈ [rad/s²], İ [A/s]) of eqs. (1)–(2) at state (q, q̇, I) and voltage u [V]."""
        n = self.n
        x_dot = self.state_derivative(np.concatenate([q, q_dot, I]), u)
        return x_dot[n : 2 * n], x_dot[2 * n :]

    def state_derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """ẋ for x = (q, q̇, I) (3n,) under voltage u (n,): :func:`rled_rhs` with NumPy."""
        return rled_rhs(NUMPY, x, u, self.aba, self._p)

    def rk4_step(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        """One classical Runge–Kutta step of length h [s] with u held constant."""
        from rledctl.sim.integrator import rk4

        return rk4(self.state_derivative, x, u, h, 1)

    def energy(self, q: np.ndarray, q_dot: np.ndarray, I: np.ndarray) -> dict[str, float]:
        """Kinetic ½q̇ᵀ(D+J)q̇, magnetic ½IᵀLI and potential energy [J] of a state."""
        q_pin = self.robot.to_pin_q(q)
        M = self.inertia(q)
        return {
            "kinetic": float(0.5 * q_dot @ M @ q_dot),
            "magnetic": float(0.5 * np.sum(np.asarray(self.actuators.L) * I * I)),
            "potential": float(pin.computePotentialEnergy(self.model, self._data, q_pin)),
        }

    def inertia(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia D(q) + J (n, n) [kg·m², kg] of the true plant (CRBA with the
        rotor inertias as armature), symmetric."""
        M = pin.crba(self.model, self._data, self.robot.to_pin_q(np.asarray(q, float)))
        return np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle


def plant_model(robot: RobotModel, deviations: PlantDeviations) -> pin.Model:
    """A copy of the robot's model with the inertial deviations and payloads applied."""
    model = robot.model.copy()
    n = robot.n
    scale = np.broadcast_to(np.asarray(deviations.inertia_scale, float), (n,))
    if np.any(scale <= 0) or not np.all(np.isfinite(scale)):
        raise ConfigError(f"plant.inertia_scale must be finite and > 0 (got {scale.tolist()})")
    for i in range(1, model.njoints):
        pi = np.asarray(model.inertias[i].toDynamicParameters()) * scale[i - 1]
        model.inertias[i] = _inertia_from_parameters(pi)
    for p in deviations.payloads:
        if not model.existFrame(p.frame):
            frames = ", ".join(f.name for f in model.frames if f.name != "universe")
            raise ConfigError(f"payload frame '{p.frame}' not found (frames: {frames})")
        if not (np.isfinite(p.mass) and p.mass > 0) or p.radius < 0:
            raise ConfigError(f"payload at '{p.frame}': mass must be > 0 and radius >= 0")
        frame = model.frames[model.getFrameId(p.frame)]
        if frame.parentJoint == 0:
            raise ConfigError(f"payload frame '{p.frame}' is on the fixed base")
        body = (
            pin.Inertia.FromSphere(p.mass, p.radius)
            if p.radius > 0
            else pin.Inertia(p.mass, np.zeros(3), np.zeros((3, 3)))
        )
        placement = frame.placement * pin.SE3(np.eye(3), np.asarray(p.offset, float))
        model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + body.se3Action(
            placement
        )
    return model


def _numbers(values) -> str:
    """(n,) numbers as one number when all equal, else a list: ``0.003`` or ``[1, 2, 1]``."""
    a = np.atleast_1d(np.asarray(values, float))
    if a.size and np.all(a == a[0]):
        return f"{a[0]:.3g}"
    return "[" + ", ".join(f"{x:.3g}" for x in a) + "]"


def _smoothing(value) -> float | list[float]:
    a = np.atleast_1d(np.asarray(value, float))
    return float(a[0]) if a.size == 1 else a.tolist()


def rled_residual(ops: Ops, x, aba: Callable, p: Mapping[str, Any]):
    """The part of q̈ (n,) [rad/s²] of eqs. (1)–(2) that the exponential integrator's linear
    part A (:class:`~rledctl.sim.integrator.ExponentialRK4`) leaves to its stages:

        N(x) = ABA(q, q̇, K_N I − τ_f(q̇)) − P I,

    P = M̂⁻¹K_N the q̈-per-ampere block of A (``p["P"]``, an (n, n) matrix of ``ops``); the
    rest of ẋ − A x is (0, ·, u/L), which the integrator applies itself.
    """
    n = x.shape[0] // 3
    q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]
    tau = p["KN"] * I
    if "viscous" in p:
        tau = tau - friction_torque(ops, q_dot, p)
    return aba(q, q_dot, tau) - ops.mtimes(p["P"], I)


def rled_rhs(ops: Ops, x, u, aba: Callable, p: Mapping[str, Any]):
    """ẋ = (q̇, q̈, İ) of eqs. (1)–(2) at x = (q, q̇, I) (3n,) under u (n,) [V]:

        q̈ = ABA(q, q̇, K_N I − τ_f(q̇)),   İ = (u − R I − K_e q̇)/L,

    ``aba(q, q̇, τ)`` the backend's articulated-body algorithm (Pinocchio's or the symbolic
    one) and ``p`` the plant's :meth:`RLEDPlant.parameters` (friction only when present).
    """
    n = x.shape[0] // 3
    q, q_dot, I = x[:n], x[n : 2 * n], x[2 * n :]
    tau = p["KN"] * I
    if "viscous" in p:
        tau = tau - friction_torque(ops, q_dot, p)
    I_dot = (u - p["R"] * I - p["Ke"] * q_dot) * p["L_inv"]
    return ops.concat([q_dot, aba(q, q_dot, tau), I_dot])


def _inertia_from_parameters(pi: np.ndarray) -> pin.Inertia:
    """``pin.Inertia.FromDynamicParameters`` that also takes a massless body (m = 0: the
    centre of mass is undefined, Pinocchio's conversion divides by m and gives NaN)."""
    if pi[0] != 0.0:
        return pin.Inertia.FromDynamicParameters(pi)
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = pi[4:]
    rot = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    return pin.Inertia(0.0, np.zeros(3), rot)
