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
        over uncomputed: a callable, called once when :attr:`content_key` is first asked);
        returns it."""
        self.__dict__["content_stamp"] = (key, self._field_ids())
        return self

    @property
    def content_key(self) -> str | None:
        """The content key of :meth:`keyed` while none of this Setup's fields has been
        replaced since (the objects it was built with, by identity), else None — as for a
        Setup wired by hand (:meth:`from_plant`) or made by :meth:`with_changes` or
        :func:`dataclasses.replace`: what a deterministic analysis of the run may be stored
        on disk under (``rledctl.studies.check.quick_check``; docs/architecture.md, Caches)."""
        stamp = self.__dict__.get("content_stamp")
        if stamp is None or stamp[1] != self._field_ids():
            return None
        key = stamp[0]
        if callable(key):
            key = key()
            self.__dict__["content_stamp"] = (key, stamp[1])
        return key

    def _field_ids(self) -> tuple[int, ...]:
        return tuple(id(getattr(self, f.name)) for f in fields(self))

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
        M = self.nominal_inertia(self.q0)
        return integrator_for(self.settings, self.plant, M, self.actuators)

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
        coefficients about q0) and ``plant`` (:meth:`RLEDPlant.parameters`)."""
        s, plant = self.settings, self.plant
        integrator = self.integrator.parameters(plant, np.asarray(self.q0, float), s.Ts)
        law = self.controller
        return {
            "loop": loop_parameters(s, self.measurement, plant),
            "law": {k: np.asarray(v, float) for k, v in law.parameters().items()}
            if hasattr(law, "parameters")
            else {},
            "integrator": integrator,
            "plant": plant.parameters(),
        }
