"""The wiring of one closed-loop run: what both backends receive (:class:`Setup`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from functools import cached_property
from typing import Any

import numpy as np

from rledctl.model.actuators import ActuatorSet
from rledctl.model.robot import RobotModel
from rledctl.model.trajectory_base import Trajectory
from rledctl.sim.integrator import ExponentialRK4
from rledctl.sim.loop import (
    LoopSettings,
    Measurement,
    integrator_for,
    loop_parameters,
    substeps_for,
)
from rledctl.sim.plant import RLEDPlant

__all__ = ["Setup"]


@dataclass(eq=False)
class Setup:
    """Everything one run needs, built from a scenario (see ``Scenario.build``).

    Attributes:
        robot: the nominal robot; actuators: true and nominal motor values.
        plant: the truth (eqs. (1)–(2)); trajectory: q_d(t).
        controller: a :class:`~rledctl.control.law.Law` (both backends) or a plain
            :class:`~rledctl.control.controller.Controller` (python backend only).
        q0, q_dot0, I0: initial plant state [rad, rad/s, A].
        settings, measurement: timing, limits and what the controller sees.
        regressor: the nominal :class:`~rledctl.symbolic.regressor.AugmentedRegressor`.
        name: the scenario's name (the result's ``info["scenario"]``).

    What a run derives from these (the plant step :attr:`integrator`: its joint groups and
    coefficients) is computed once per Setup and kept; :func:`dataclasses.replace` makes a new
    Setup that derives it again. :attr:`content_key` names the scenario content a Setup was
    built from (:meth:`keyed`), for analyses stored on disk.
    """

    robot: RobotModel
    actuators: ActuatorSet
    plant: RLEDPlant
    trajectory: Trajectory
    controller: Any
    q0: np.ndarray
    q_dot0: np.ndarray | None
    I0: np.ndarray | None
    settings: LoopSettings
    measurement: Measurement
    regressor: Any
    name: str = "setup"

    @classmethod
    def from_plant(
        cls,
        plant: RLEDPlant,
        controller: Any,
        trajectory: Trajectory,
        q0: np.ndarray,
        q_dot0: np.ndarray | None = None,
        I0: np.ndarray | None = None,
        settings: LoopSettings | None = None,
        measurement: Measurement | None = None,
        name: str = "setup",
    ) -> Setup:
        """The wiring of a plant and a controller by hand (no scenario file): the robot and
        actuators are the plant's, the regressor the controller's (if it has one); settings
        default to :class:`~rledctl.sim.loop.LoopSettings`, measurement to exact sampling.
        q0, q_dot0, I0: initial plant state [rad, rad/s, A] (velocity and current default 0)."""
        return cls(
            robot=plant.robot,
            actuators=plant.actuators,
            plant=plant,
            trajectory=trajectory,
            controller=controller,
            q0=np.asarray(q0, float),
            q_dot0=q_dot0,
            I0=I0,
            settings=settings or LoopSettings(),
            measurement=measurement or Measurement(),
            regressor=getattr(controller, "regressor", None),
            name=name,
        )

    def with_changes(self, **fields: Any) -> Setup:
        """A copy with ``fields`` replaced (as :func:`dataclasses.replace`) that keeps the
        derived plant step when its inputs are unchanged: the plant, robot, actuators and
        q0, and the settings' Ts, substeps and coupling_threshold (a new duration, controller,
        trajectory or measurement does not rebuild the integrator)."""
        new = replace(self, **fields)
        # the numbers derived so far, each valid while its inputs are (:meth:`_derived`)
        new.__dict__["derived_values"] = self._values()
        derived = self.__dict__.get("integrator")
        if derived is None or {"robot", "actuators", "plant", "q0"} & set(fields):
            return new
        a, b = self.settings, new.settings
        if (a.Ts, a.substeps, a.coupling_threshold) == (b.Ts, b.substeps, b.coupling_threshold):
            new.__dict__["integrator"] = derived
        return new

    def keyed(self, key: str | Callable[[], str | None] | None) -> Setup:
        """Mark this Setup as built from content of SHA-256 ``key``
        (:meth:`rledctl.sim.scenario.Scenario.content_key`, which ``Scenario.build`` hands
        over uncomputed: a callable, called once when a content key is first asked);
        returns it."""
        objects = {f.name: getattr(self, f.name) for f in fields(self)}
        self._values()["content"] = [(objects, key)]
        return self

    @property
    def content_key(self) -> str | None:
        """The content key of :meth:`keyed` while none of this Setup's fields has been
        replaced since (the objects it was built with, by identity), else None — as for a
        Setup wired by hand (:meth:`from_plant`) or made by :meth:`with_changes` or
        :func:`dataclasses.replace`: what a deterministic analysis of the run may be stored
        on disk under (``rledctl.studies.check.quick_check``; docs/architecture.md, Caches)."""
        return self._content_of(tuple(f.name for f in fields(self)))

    def _content_of(self, names: tuple[str, ...]) -> str | None:
        """The content key of the Setup this one is (or was copied from by
        :meth:`with_changes`) while its fields ``names`` are still the objects that Setup was
        built with: what a computation from those fields alone may be stored under."""
        kept = self._values().get("content")
        if not kept:
            return None
        objects, key = kept[0]
        if any(getattr(self, name) is not objects[name] for name in names):
            return None
        if callable(key):
            key = key()
            kept[0] = (objects, key)
        return key

    def _values(self) -> dict[str, list[tuple[tuple, Any]]]:
        """The derived numbers, shared with the copies :meth:`with_changes` makes."""
        return self.__dict__.setdefault("derived_values", {})

    def _derived(self, name: str, inputs: tuple, compute: Callable[[], Any]) -> Any:
        """``compute()`` once for ``inputs`` (objects compared by identity, numbers by
        value): this Setup and its copies (:meth:`with_changes`) reuse it while their inputs
        of ``name`` are those (the last :data:`_DERIVED_PER_NAME` sets of inputs kept: a
        check's plant without Coulomb friction beside the run's)."""
        kept = self._values().setdefault(name, [])
        for held, value in kept:
            if _same(held, inputs):
                return value
        value = compute()
        kept.append((inputs, value))
        del kept[:-_DERIVED_PER_NAME]
        return value

    @property
    def substeps(self) -> int:
        """Plant integration steps per sample (:func:`~rledctl.sim.loop.substeps_for`)."""
        return substeps_for(self.settings, self.plant)

    @cached_property
    def integrator(self) -> ExponentialRK4:
        """The plant step of every sample (:func:`~rledctl.sim.loop.integrator_for`): its
        substeps, and the joints it integrates together, chosen from the *nominal* model —
        D0(q0) + J0 and the nominal motors, which every plant of a sweep over plant
        uncertainty shares, so that they share one generated step (its numbers, e^{hA} and the
        rest, are the true plant's)."""
        s, plant = self.settings, self.plant

        def groups() -> list[list[int]]:
            M = self.nominal_inertia(self.q0)
            return [list(g) for g in integrator_for(s, plant, M, self.actuators).groups]

        chosen = self._stored("integrator_groups", groups, _PLANT_STEP_FIELDS)
        return ExponentialRK4(plant.n, tuple(tuple(g) for g in chosen), substeps_for(s, plant))

    def nominal_inertia(self, q) -> np.ndarray:
        """D0(q) + J0 (n, n) [kg·m²]: the nominal robot's joint-space inertia with the nominal
        rotor inertias (the controller's model of eq. (1))."""
        return self.robot.inertia(q, self.actuators.J0)

    def law_context(self, Ts: float | None = None):
        """The :class:`~rledctl.control.registry.LawContext` a law's factory gets for this
        run: its nominal robot and regressor, actuators, trajectory, Ts [s] (``Ts``, else the
        run's) and true plant — to build another law (or other gains) for the same arm."""
        from rledctl.control.registry import LawContext

        Ts = self.settings.Ts if Ts is None else Ts
        return LawContext(
            self.robot, self.regressor, self.actuators, self.trajectory, Ts, self.plant
        )

    def x0(self) -> np.ndarray:
        """The plant's state at sample 0, x = (q0, q̇0, I0) (3n,) [rad, rad/s, A]; q̇0 and
        I0 default to zero."""
        z = np.zeros(self.plant.n)
        parts = [
            self.q0,
            z if self.q_dot0 is None else self.q_dot0,
            z if self.I0 is None else self.I0,
        ]
        return np.concatenate([np.asarray(v, float).ravel() for v in parts])

    def parameter_values(self) -> dict[str, dict[str, np.ndarray]]:
        """The numbers of one run by section, as both backends (and an ensemble) feed them to
        :func:`~rledctl.sim.loop.closed_loop_sample`: ``loop`` (Ts/substeps, noise, limits,
        encoder), ``law`` (the law's parameters), ``integrator`` (the exponential RK4's
        coefficients about q0) and ``plant`` (:meth:`RLEDPlant.parameters`). Each section is
        derived once for this Setup and its :meth:`with_changes` copies while its inputs (by
        identity) are unchanged; its arrays are shared: read them, do not write them."""
        s, plant, law = self.settings, self.plant, self.controller
        sections = {
            "loop": self._derived(
                "loop",
                (s, self.measurement, plant),
                lambda: loop_parameters(s, self.measurement, plant),
            ),
            "law": self._derived(
                "law",
                (law,),
                lambda: (
                    {k: np.asarray(v, float) for k, v in law.parameters().items()}
                    if hasattr(law, "parameters")
                    else {}
                ),
            ),
            "integrator": self.integrator_parameters(),
            "plant": self._derived("plant", (plant,), plant.parameters),
        }
        # derived once: each call gets its own mappings of the shared (read-only) arrays
        return {name: dict(values) for name, values in sections.items()}

    def integrator_parameters(self) -> dict[str, np.ndarray]:
        """The plant step's coefficients (its matrix exponentials, :meth:`~rledctl.sim.
        integrator.ExponentialRK4.parameters`) about q0 for the true plant at Ts: computed once
        for this Setup and the copies :meth:`with_changes` makes with the same plant,
        integrator, q0 and Ts."""
        s, plant, q0 = self.settings, self.plant, self.q0

        def numbers() -> dict[str, list[float]]:
            c = self.integrator.parameters(plant, np.asarray(q0, float), s.Ts)
            return {k: np.asarray(v, float).tolist() for k, v in c.items()}

        return self._derived(
            "integrator",
            (self.integrator, plant, q0, float(s.Ts)),
            lambda: {
                k: np.asarray(v, float)
                for k, v in self._stored("integrator", numbers, _PLANT_STEP_FIELDS).items()
            },
        )

    def _stored(self, what: str, compute: Callable[[], Any], names: tuple[str, ...]) -> Any:
        """``compute()`` (JSON-able) from the fields ``names`` alone, stored on disk
        (:func:`rledctl.cache.analysis`) under ``what`` and the content key of the Setup whose
        objects those fields are (:meth:`_content_of`: this one, or the one it was copied
        from), when there is one: a warm re-run of an unchanged scenario reads the plant
        step's joint groups and coefficients instead of deriving them (and importing SciPy's
        matrix exponential: 0.2 s). JSON keeps every float (its shortest repr), so the
        numbers are the computed ones bit for bit."""
        from rledctl.cache import analysis

        return analysis(self._content_of(names), f"sim.system.{what}", compute)

    def true_alpha_ak(self, rigid_only: bool = False) -> np.ndarray:
        """α_ak of eq. (5) of the true plant (its inertias, payload, true K_N and J, its
        friction in the regressor's friction entries) (Σm_i,) — what the law's α̂ should
        learn; with ``rigid_only`` the rigid-body entries alone (the regressor's
        ``rigid_index``: α_ak of its base without friction columns). Computed once per
        regressor, plant and actuators (the copies of :meth:`with_changes` share it)."""
        reg, plant, act = self.regressor, self.plant, self.actuators
        alpha = self._derived(
            "true_alpha_ak",
            (reg, plant, act),
            lambda: np.asarray(reg.alpha_ak(plant.model, act, plant.friction_model), float),
        )
        if rigid_only and reg.base is not None:
            return alpha[reg.rigid_index()]
        return alpha


#: The fields the plant step's joint groups and coefficients are derived from.
_PLANT_STEP_FIELDS = ("robot", "actuators", "plant", "q0", "settings")

#: The sets of inputs :meth:`Setup._derived` keeps a value for, per name.
_DERIVED_PER_NAME = 4


def _same(a: tuple, b: tuple) -> bool:
    """Two tuples of inputs hold the same objects (numbers: the same values)."""
    return len(a) == len(b) and all(
        x is y or (isinstance(x, float) and isinstance(y, float) and x == y)
        for x, y in zip(a, b, strict=True)
    )
