"""Declared uncertainty: the set of plants a user says the controller may meet.

A scenario's ``uncertainty:`` section (schema :class:`~rledctl.sim.scenario_spec.
UncertaintySpec`) states what is not known::

    uncertainty:
      payload: {mass: [0.1, 3.0], frame: tool0, com_box: [[-0.02, -0.02, 0], [0.02, 0.02, 0.1]]}
      inertia_scale: [0.7, 1.3]          # each link's inertial parameters × a factor in here
      electrical: {L_scale: [0.8, 1.2], R_scale: [0.8, 1.2], Ke_scale: [0.8, 1.2],
                   KN_scale: [0.9, 1.1]}  # each joint's true value × a factor in here
      friction: {viscous_scale: [0.5, 1.5], coulomb_scale: [0.5, 1.5]}  # × the file's b, c
                                         # (or absolute: viscous: [2, 10], coulomb: [0.5, 1.5])
      measurement: {encoder_counts: 131072, current_noise_std: 0.01}   # every plant's sensors
      samples: 48                        # plants a robustness study samples
      seed: 0

The set is a box: the payload mass and its centre of mass, one inertia factor per link and
one factor per joint and motor value, each anywhere in its interval, independently.
:class:`DeclaredUncertainty` draws plants from it (:meth:`~DeclaredUncertainty.sample`: Latin
hypercube, seeded) and lists its *vertices* (:meth:`~DeclaredUncertainty.vertices`, 8):
payload mass {low, high} × inertia {low, high} (all links) × motors {fast, slow} (× friction
{low, high}, all joints, when declared), where the
*fast* motor corner (K_N high, L low, R high, Ke high) gives the stiffest, quickest loop and the
*slow* one (K_N low, L high, R low, Ke low) the weakest; the payload's centre of mass at the
box's corner farthest from the frame. :meth:`~DeclaredUncertainty.scenarios` turns plants into
scenarios (the plant section replaced, the sensors applied), which is what a robustness sweep
(``uncertainty: from_scenario``) and ``rledctl tune --robust`` run.

:func:`design_bounds` computes what ``gains: auto`` needs from the set
(:class:`~rledctl.control.gain_design.UncertaintyBounds`): the hull of every declared plant's
α_ak of eq. (5) (exact for the inertia factors and K_N, which α_ak is linear in, per link and
per joint; the payload at its mass and centre-of-mass corners), the α_ak of the vertices, the
lightest joint inertia and the largest coupling over the vertices along q_d, and the motor
deviations δ of eq. (16) over the set.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from rledctl.errors import ConfigError
from rledctl.model.friction import JointFriction
from rledctl.sim.plant import Payload, PlantDeviations, plant_model
from rledctl.sim.scenario_spec import UncertaintySpec

__all__ = [
    "DeclaredUncertainty",
    "PlantSample",
    "declared_bounds",
    "design_bounds",
    "sweep_axes",
    "MOTOR_VALUES",
]

#: The motor values the set may scale, as ``plant.electrical.<name>_scale``.
MOTOR_VALUES = ("L", "R", "Ke", "KN")

#: Direction of each motor value at the *fast* corner (+1: high end, −1: low end).
_FAST = {"L": -1, "R": +1, "Ke": +1, "KN": +1}


@dataclass(frozen=True)
class PlantSample:
    """One plant of the declared set.

    Attributes:
        label: ``vertex <tags>`` or ``sample <i>``.
        payload_mass: [kg] (0: no payload); payload_com: (3,) in the payload's frame [m].
        inertia_scale: (n,) factor per link.
        motor_scale: ``{"L": (n,), "R": ..., "Ke": ..., "KN": ...}`` factors on the actuator
            file's true values (only those the set declares).
        friction: ``{"viscous": (n,), "coulomb": (n,)}`` the plant's b [N·m·s/rad] and c
            [N·m] (only those the set declares).
    """

    label: str
    payload_mass: float
    payload_com: tuple[float, float, float]
    inertia_scale: tuple[float, ...]
    motor_scale: dict[str, tuple[float, ...]]
    friction: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "payload_mass": self.payload_mass,
            "payload_com": list(self.payload_com),
            "inertia_scale": list(self.inertia_scale),
            **{f"{k}_scale": list(v) for k, v in self.motor_scale.items()},
            **{k: list(v) for k, v in self.friction.items()},
        }


@dataclass(frozen=True)
class DeclaredUncertainty:
    """The declared set of an ``uncertainty`` section for an arm of ``n`` joints."""

    spec: UncertaintySpec
    n: int
    base_friction: JointFriction | None = None

    @classmethod
    def of(cls, scenario) -> DeclaredUncertainty | None:
        """The scenario's declared set (None without an ``uncertainty`` section); friction
        scales apply to the robot file's friction (:meth:`Scenario.file_friction`)."""
        spec = scenario.spec.uncertainty
        if spec is None:
            return None
        base = scenario.file_friction() if spec.friction is not None else None
        return cls(spec, scenario.build_robot().n, base)

    def friction_intervals(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``viscous`` / ``coulomb`` → ((n,) low, (n,) high) of the plant's b, c: the
        declared absolute range, or the scale range × the base friction."""
        f = self.spec.friction
        out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        if f is None:
            return out
        base = self.base_friction or JointFriction.build(self.n)
        for name, values in (("viscous", base.viscous), ("coulomb", base.coulomb)):
            absolute, scale = getattr(f, name), getattr(f, f"{name}_scale")
            if absolute is not None:
                out[name] = (np.full(self.n, absolute[0]), np.full(self.n, absolute[1]))
            elif scale is not None:
                out[name] = (scale[0] * values, scale[1] * values)
        return out

    # ------------------------------------------------------------------ the box

    def intervals(self) -> dict[str, tuple[float, float]]:
        """name → (low, high) of every uncertain number: ``payload_mass``, ``com_x/y/z``,
        ``inertia_scale``, ``<L|R|Ke|KN>_scale``."""
        s, out = self.spec, {}
        if s.payload is not None:
            out["payload_mass"] = tuple(s.payload.mass)
            lo, hi = self._com_box()
            for axis, a, b in zip("xyz", lo, hi, strict=True):
                out[f"com_{axis}"] = (a, b)
        if s.inertia_scale is not None:
            out["inertia_scale"] = tuple(s.inertia_scale)
        if s.electrical is not None:
            for name in MOTOR_VALUES:
                r = getattr(s.electrical, f"{name}_scale")
                if r is not None:
                    out[f"{name}_scale"] = tuple(r)
        for name in self.friction_intervals():
            out[f"friction_{name}"] = (0.0, 1.0)  # a quantile of each joint's own range
        return out

    def _com_box(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.spec.payload
        if p.com_box is None:
            c = np.asarray(p.offset, float)
            return c, c.copy()
        return np.asarray(p.com_box[0], float), np.asarray(p.com_box[1], float)

    def nominal(self) -> PlantSample:
        """The middle of the box (payload at its mean mass, factors at their midpoints)."""
        return self._plant("centre", {k: 0.5 for k in self._names()})

    def _names(self) -> list[str]:
        return list(self.intervals())

    def _plant(self, label: str, u: dict[str, Any]) -> PlantSample:
        """The plant at quantiles u ∈ [0, 1] per name (a scalar, or (n,) per link/joint)."""
        box = self.intervals()
        n = self.n

        def at(name: str, q, size: int | None) -> Any:
            lo, hi = box[name]
            value = lo + np.asarray(q, float) * (hi - lo)
            return value if size is None else np.broadcast_to(value, (size,)).astype(float)

        mass = float(at("payload_mass", u["payload_mass"], None)) if "payload_mass" in box else 0.0
        com = tuple(
            float(at(f"com_{a}", u[f"com_{a}"], None)) if f"com_{a}" in box else 0.0 for a in "xyz"
        )
        if self.spec.payload is not None and self.spec.payload.com_box is None:
            com = tuple(float(x) for x in self.spec.payload.offset)
        inertia = (
            tuple(float(x) for x in at("inertia_scale", u["inertia_scale"], n))
            if "inertia_scale" in box
            else (1.0,) * n
        )
        motors = {
            name: tuple(float(x) for x in at(f"{name}_scale", u[f"{name}_scale"], n))
            for name in MOTOR_VALUES
            if f"{name}_scale" in box
        }
        friction = {}
        for name, (lo, hi) in self.friction_intervals().items():
            q = np.broadcast_to(np.asarray(u[f"friction_{name}"], float), (n,))
            friction[name] = tuple(float(x) for x in lo + q * (hi - lo))
        return PlantSample(label, mass, com, inertia, motors, friction)

    def vertices(self) -> list[PlantSample]:
        """The set's 8 vertices (module docstring), fewer when a part is not declared."""
        box = self.intervals()
        far = self._far_corner()
        masses = [0.0, 1.0] if "payload_mass" in box else [None]
        inertias = [0.0, 1.0] if "inertia_scale" in box else [None]
        motors = ["fast", "slow"] if any(f"{m}_scale" in box for m in MOTOR_VALUES) else [None]
        frictions = [0.0, 1.0] if self.friction_intervals() else [None]
        out = []
        for m, s, e, f in itertools.product(masses, inertias, motors, frictions):
            u: dict[str, Any] = {}
            tags = []
            if m is not None:
                u["payload_mass"] = m
                tags.append(f"payload {'high' if m else 'low'}")
                for a, c in zip("xyz", far, strict=True):
                    u[f"com_{a}"] = c
            if s is not None:
                u["inertia_scale"] = s
                tags.append(f"inertia {'high' if s else 'low'}")
            if e is not None:
                for name in MOTOR_VALUES:
                    sign = _FAST[name] if e == "fast" else -_FAST[name]
                    u[f"{name}_scale"] = 1.0 if sign > 0 else 0.0
                tags.append(f"motors {e}")
            if f is not None:
                for name in self.friction_intervals():
                    u[f"friction_{name}"] = f
                tags.append(f"friction {'high' if f else 'low'}")
            out.append(self._plant("vertex " + ", ".join(tags), u))
        return out

    def _far_corner(self) -> tuple[float, float, float]:
        """Quantiles of the centre-of-mass box corner farthest from the frame's origin."""
        if self.spec.payload is None:
            return (0.5, 0.5, 0.5)
        lo, hi = self._com_box()
        return tuple(1.0 if abs(b) >= abs(a) else 0.0 for a, b in zip(lo, hi, strict=True))

    def sample(self, count: int | None = None, seed: int | None = None) -> list[PlantSample]:
        """``count`` plants (default ``samples``) drawn by Latin hypercube: each uncertain
        number (per link and per joint its own) in ``count`` equal strata, one draw each,
        from a stream seeded by ``seed`` (default the section's)."""
        count = int(self.spec.samples if count is None else count)
        rng = np.random.default_rng(self.spec.seed if seed is None else seed)
        per = {
            "payload_mass": 1,
            "com_x": 1,
            "com_y": 1,
            "com_z": 1,
            "inertia_scale": self.n,
            **{f"{m}_scale": self.n for m in MOTOR_VALUES},
            "friction_viscous": self.n,
            "friction_coulomb": self.n,
        }
        draws: dict[str, np.ndarray] = {}
        for name in self._names():
            k = per[name]
            u = (np.argsort(rng.random((count, k)), axis=0) + rng.random((count, k))) / count
            draws[name] = u
        out = []
        for i in range(count):
            u = {name: (d[i, 0] if d.shape[1] == 1 else d[i]) for name, d in draws.items()}
            out.append(self._plant(f"sample {i}", u))
        return out

    # ------------------------------------------------------------------ plants

    def deviations(self, sample: PlantSample, base: PlantDeviations | None = None):
        """The plant's :class:`~rledctl.sim.plant.PlantDeviations` for ``sample`` (the base's
        friction kept)."""
        base = base or PlantDeviations()
        payloads = ()
        if self.spec.payload is not None and sample.payload_mass > 0:
            p = self.spec.payload
            payloads = (Payload(sample.payload_mass, p.frame, sample.payload_com, p.radius),)
        return replace(
            base,
            inertia_scale=tuple(sample.inertia_scale),
            payloads=payloads,
            viscous_friction=sample.friction.get("viscous", base.viscous_friction),
            coulomb_friction=sample.friction.get("coulomb", base.coulomb_friction),
        )

    def actuators(self, sample: PlantSample, actuators):
        """The true actuators of ``sample``: the file's true values × the motor factors."""
        scales = {f"{k}_scale": np.asarray(v, float) for k, v in sample.motor_scale.items()}
        return actuators.with_true(**scales) if scales else actuators

    def scenarios(self, scenario, samples: list[PlantSample]) -> list[Any]:
        """``scenario`` once per plant: its ``plant`` section's inertia, payload and motor
        factors replaced by the sample's (its friction and limits kept), the declared
        sensors applied, named ``<name> [<label>]``."""
        base = scenario.spec.plant.model_dump()
        meas = self.spec.measurement
        measurement = {}
        if meas is not None:
            measurement = {k: v for k, v in meas.model_dump().items() if v is not None}
        out = []
        for s in samples:
            plant = dict(base)
            plant["inertia_scale"] = list(s.inertia_scale)
            if self.spec.payload is not None:
                p = self.spec.payload
                plant["payload"] = (
                    {
                        "mass": s.payload_mass,
                        "frame": p.frame,
                        "offset": list(s.payload_com),
                        "radius": p.radius,
                    }
                    if s.payload_mass > 0
                    else None
                )
            electrical = dict(base.get("electrical") or {})
            for k, v in s.motor_scale.items():
                if electrical.get(k) is not None:
                    raise ConfigError(
                        f"{scenario.where()}: uncertainty.electrical.{k}_scale: the plant section "
                        f"gives {k} itself; give one of them"
                    )
                given = electrical.get(f"{k}_scale")
                factor = np.asarray(v, float) * (1.0 if given is None else np.asarray(given, float))
                electrical[f"{k}_scale"] = [float(x) for x in np.broadcast_to(factor, (self.n,))]
            plant["electrical"] = electrical or None
            if s.friction:
                plant["friction"] = {
                    **(base.get("friction") or {}),
                    **{k: list(v) for k, v in s.friction.items()},
                }
            sections: dict[str, Any] = {"plant": plant, "name": f"{scenario.name} [{s.label}]"}
            if measurement:
                sections["measurement"] = measurement
            out.append(scenario.with_updates(**sections))
        return out


def design_bounds(unc: DeclaredUncertainty, regressor, robot, actuators, q_samples: np.ndarray):
    """What ``gains: auto`` needs from the declared set (module docstring).

    Args:
        unc: the declared set; regressor: the arm's Φa / α_ak (eqs. (4), (5)).
        robot: the nominal :class:`~rledctl.model.robot.RobotModel`.
        actuators: the scenario's actuator set (true values: the file's, J true).
        q_samples: (N, n) joint positions along q_d [rad].

    Returns:
        :class:`~rledctl.control.gain_design.UncertaintyBounds`.
    """
    import pinocchio as pin

    from rledctl.control.gain_design import UncertaintyBounds

    verts = unc.vertices()
    base = PlantDeviations(
        viscous_friction=None if unc.base_friction is None else unc.base_friction.viscous,
        coulomb_friction=None if unc.base_friction is None else unc.base_friction.coulomb,
    )
    alphas = []
    for v in verts:
        dev = unc.deviations(v, base)
        alphas.append(
            regressor.alpha_ak(
                plant_model(robot, dev), unc.actuators(v, actuators), dev.joint_friction(robot.n)
            )
        )
    alphas = np.array(alphas)
    lo, hi = _alpha_hull(unc, regressor, robot, actuators)
    lo, hi = np.minimum(lo, alphas.min(axis=0)), np.maximum(hi, alphas.max(axis=0))
    # the joint inertias along q_d at every vertex: the lightest, and the coupling
    J = np.asarray(actuators.J, float)
    M_min = np.full(robot.n, np.inf)
    Ms_all = []
    for v in verts:
        model = plant_model(robot, unc.deviations(v))
        model.armature = J.copy()
        data = model.createData()
        Ms = []
        for qp in np.atleast_2d(robot.to_pin_q(q_samples)):
            M = np.array(pin.crba(model, data, qp))
            Ms.append(np.triu(M) + np.triu(M, 1).T)
        Ms = np.array(Ms)
        M_min = np.minimum(M_min, np.diagonal(Ms, axis1=1, axis2=2).min(axis=0))
        Ms_all.append(Ms)
    s = np.sqrt(M_min)
    coupling = max(
        float(np.max(np.linalg.eigvalsh(s[:, None] * np.linalg.inv(M) * s[None, :])))
        for Ms in Ms_all
        for M in Ms
    )
    # δ of eq. (16) over the set: max_j max over the factor interval of |factor·true − nominal|
    box = unc.intervals()
    dev = []
    for name, nominal in (("L", actuators.L0), ("R", actuators.R0), ("Ke", actuators.Ke0)):
        true = np.asarray(getattr(actuators, name), float)
        lo_f, hi_f = box.get(f"{name}_scale", (1.0, 1.0))
        d = np.maximum(np.abs(lo_f * true - nominal), np.abs(hi_f * true - nominal))
        dev.append(float(np.max(d, initial=0.0)))
    labels = tuple(v.label for v in verts)
    return UncertaintyBounds(
        alpha_lo=lo,
        alpha_hi=hi,
        alpha_vertices=alphas,
        vertex_labels=labels,
        M_min=M_min,
        coupling=max(1.0, coupling),
        motor_deviation=np.array(dev),
    )


def _alpha_hull(unc: DeclaredUncertainty, regressor, robot, actuators):
    """Per-component bounds of α_ak over the set: α_a is linear in each link's inertial
    parameters (so each link's factor contributes its interval's end of the right sign) and in
    the payload's (m, m·c, inertia, taken at the mass and centre-of-mass corners); α_ak row i is
    α_a row i / K_N,i, K_N,i at either end of its interval."""
    box = unc.intervals()
    n = robot.n
    base = regressor.alpha_a(plant_model(robot, PlantDeviations()), actuators)
    lo_s, hi_s = box.get("inertia_scale", (1.0, 1.0))
    lo, hi = base.copy(), base.copy()
    for link in range(n):
        scale = np.ones(n)
        scale[link] = 2.0
        delta = regressor.alpha_a(
            plant_model(robot, PlantDeviations(inertia_scale=scale)), actuators
        )
        delta = delta - base  # the link's own parameters' part of α_a (at factor 1)
        a, b = (lo_s - 1.0) * delta, (hi_s - 1.0) * delta
        lo += np.minimum(a, b)
        hi += np.maximum(a, b)
    if unc.spec.payload is not None:
        p = unc.spec.payload
        c_lo, c_hi = unc._com_box()
        extra = []
        for mass in p.mass:
            for corner in itertools.product(*zip(c_lo, c_hi, strict=True)):
                if mass <= 0:
                    extra.append(np.zeros_like(base))
                    continue
                dev = PlantDeviations(payloads=(Payload(mass, p.frame, tuple(corner), p.radius),))
                extra.append(regressor.alpha_a(plant_model(robot, dev), actuators) - base)
        extra = np.array(extra)
        lo += np.minimum(extra.min(axis=0), 0.0)
        hi += np.maximum(extra.max(axis=0), 0.0)
    if regressor.friction_terms:  # the friction entries: the declared ranges (or the base)
        f0 = unc.base_friction or JointFriction.build(n)
        ranges = unc.friction_intervals()
        for term, value in (("viscous", f0.viscous), ("coulomb", f0.coulomb_mean)):
            if term in regressor.friction_terms:
                i = regressor.friction_index(term)
                lo[i], hi[i] = ranges.get(term, (value, value))
    KN = np.asarray(actuators.KN, float)
    k_lo, k_hi = box.get("KN_scale", (1.0, 1.0))
    rows = [regressor.expand_rows(KN * f) for f in (k_lo, k_hi)]
    cands = np.array([lo / r for r in rows] + [hi / r for r in rows])
    return cands.min(axis=0), cands.max(axis=0)


def declared_bounds(
    spec: UncertaintySpec | None,
    regressor,
    robot,
    actuators,
    trajectory,
    duration: float,
    points: int = 50,
    base_friction: JointFriction | None = None,
):
    """:func:`design_bounds` of a scenario's ``uncertainty`` section along q_d(t) sampled at
    ``points`` times over [0, max(duration, 10 s)] (the horizon of ``gains: auto``); None
    without a section. What ``gains: auto`` and ``rledctl check`` use. ``base_friction``: the
    plant friction the section's friction scales multiply (the scenario's plant's)."""
    if spec is None:
        return None
    from rledctl.control.gain_design import HORIZON

    T = max(float(duration), HORIZON)
    q = trajectory.evaluate(np.linspace(0.0, T, max(2, int(points))))[0]
    unc = DeclaredUncertainty(spec, robot.n, base_friction)
    return design_bounds(unc, regressor, robot, actuators, q)


def sweep_axes(unc: DeclaredUncertainty) -> tuple[dict[str, dict[str, float]], dict[str, Any]]:
    """The declared set as a sweep's axes and fixed values (``uncertainty: from_scenario`` in a
    sweep file, :mod:`rledctl.studies.sweep`): one ``{low, high}`` axis per uncertain number
    — ``plant.payload.mass``, ``plant.payload.offset[k]`` (the centre-of-mass box),
    ``plant.inertia_scale[i]`` per link, ``plant.electrical.<L|R|Ke|KN>_scale[i]`` per joint
    (replacing the base's factors) — and ``fixed``: the lists and the payload those paths
    set entries of, and the declared sensors (``measurement.*``)."""
    box, n = unc.intervals(), unc.n
    axes: dict[str, dict[str, float]] = {}
    fixed: dict[str, Any] = {}
    spec = unc.spec
    if spec.payload is not None:
        p = spec.payload
        lo, hi = unc._com_box()
        fixed["plant.payload"] = {
            "mass": float(p.mass[1]),
            "frame": p.frame,
            "offset": [float(x) for x in lo],
            "radius": float(p.radius),
        }
        axes["plant.payload.mass"] = {"low": p.mass[0], "high": p.mass[1]}
        for k in range(3):
            if hi[k] > lo[k]:
                axes[f"plant.payload.offset[{k}]"] = {"low": float(lo[k]), "high": float(hi[k])}
    if "inertia_scale" in box:
        fixed["plant.inertia_scale"] = [1.0] * n
        lo_s, hi_s = box["inertia_scale"]
        for i in range(n):
            axes[f"plant.inertia_scale[{i}]"] = {"low": lo_s, "high": hi_s}
    for name in MOTOR_VALUES:
        if f"{name}_scale" in box:
            fixed[f"plant.electrical.{name}_scale"] = [1.0] * n
            lo_s, hi_s = box[f"{name}_scale"]
            for i in range(n):
                axes[f"plant.electrical.{name}_scale[{i}]"] = {"low": lo_s, "high": hi_s}
    for name, (lo, hi) in unc.friction_intervals().items():
        fixed[f"plant.friction.{name}"] = [float(x) for x in lo]
        for i in range(n):
            if hi[i] > lo[i]:
                axes[f"plant.friction.{name}[{i}]"] = {"low": float(lo[i]), "high": float(hi[i])}
    if spec.measurement is not None:
        for k, v in spec.measurement.model_dump().items():
            if v is not None:
                fixed[f"measurement.{k}"] = v
    return axes, fixed
