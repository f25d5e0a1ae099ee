"""Laws by name: the built-in ones and any a user registers (compiled, swept and exported alike).

A factory builds a law from a scenario's ``controller.gains`` mapping and a
:class:`LawContext` (the nominal model the law is designed on — its G(q), RNEA, M(q), Φa as
functions a law calls on both backends, its nominal motor values — and the true plant for
the full-knowledge baselines)::

    from rledctl.control import register_law
    from rledctl.control.examples import PDCurrent  # a Law subclass (or your own)

    @register_law("pd_current")
    def make_pd(gains, ctx):
        return PDCurrent(ctx, **gains)

A scenario then says ``controller: {name: pd_current, gains: {...}}``; when the law lives in
a file, ``controller: {plugin: my_laws.py, name: pd_current}`` imports that file first
(relative to the scenario, or to the ``--controller`` file naming it), as a module of a
package made of its folder (so it imports the modules beside it relatively), and a sweep's
workers import it too. docs/custom_laws.md is the walk-through.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.cache import LRUCache, memo_table
from rledctl.control.computed_torque import ComputedTorque
from rledctl.control.gains import HybridGains
from rledctl.control.hybrid import HybridAdaptiveRobust, hybrid_fixed
from rledctl.control.law import Law, user_error
from rledctl.control.model_functions import ModelFunctions, nominal_model_functions
from rledctl.control.su1995 import Su1995
from rledctl.errors import ConfigError, RledError
from rledctl.model.friction import MIN_SMOOTHING, JointFriction
from rledctl.ops import ModelFunction

__all__ = [
    "LawContext",
    "LawFactory",
    "available_laws",
    "build_controller",
    "build_law",
    "load_plugin",
    "register_law",
]


@dataclass(frozen=True, eq=False)
class LawContext:
    """What a law factory may use: the nominal model the law is designed on (and, for the
    full-knowledge baselines only, the true plant).

    Attributes:
        robot: the nominal :class:`~rledctl.model.robot.RobotModel`.
        regressor: its :class:`~rledctl.symbolic.regressor.AugmentedRegressor`.
        actuators: the :class:`~rledctl.model.actuators.ActuatorSet` (true and nominal values;
            a law that does not know the truth uses only :attr:`nominal`).
        trajectory: the desired q_d(t) (for a :class:`~rledctl.control.law.LawStepper`; the
            simulator passes r).
        Ts: sample period [s].
        plant: the true :class:`~rledctl.sim.plant.RLEDPlant` or None (full-knowledge laws).

    The nominal model's quantities, each a :class:`~rledctl.ops.ModelFunction` a law calls
    as ``ops.call(ctx.gravity, q)`` on both backends and in the C export
    (:mod:`rledctl.control.model_functions`): :attr:`rnea`, :attr:`gravity`,
    :attr:`inertia`, :attr:`phi_a`, :attr:`phi_a_dot` (all in :meth:`model_functions`);
    and the numbers :attr:`nominal` (the actuators' nominal constants), :attr:`alpha_a`
    and :attr:`alpha_ak` (eqs. (4)–(5) of the nominal model).
    """

    robot: Any
    regressor: Any
    actuators: Any
    trajectory: Any
    Ts: float
    plant: Any = None

    @cached_property
    def nominal(self):
        """The actuators as the controller believes them (``actuators.nominal()``): ``.L``
        [H], ``.R`` [Ω], ``.Ke`` [V·s/rad], ``.KN`` [N·m/A], ``.J`` [kg·m²] are the nominal
        L0, R0, Ke0, KN0, J0 (n,); ``.voltage_limit`` [V] (n,), ``np.inf`` where none."""
        return self.actuators.nominal()

    @cached_property
    def _functions(self) -> ModelFunctions:
        return nominal_model_functions(self.robot, self.regressor, self.actuators)

    def model_functions(self) -> dict[str, ModelFunction]:
        """``{"rnea", "gravity", "inertia", "phi_a", "phi_a_dot"}`` → the nominal model's
        :class:`~rledctl.ops.ModelFunction` (the attributes below)."""
        return self._functions.as_dict()

    @property
    def rnea(self) -> ModelFunction:
        """τ = RNEA(q, q̇, q̈) = (D(q) + J0) q̈ + B(q, q̇) q̇ + G(q) [N·m], nominal (eq. (1))."""
        return self._functions.rnea

    @property
    def gravity(self) -> ModelFunction:
        """G(q) [N·m] (n,) of the nominal model."""
        return self._functions.gravity

    @property
    def inertia(self) -> ModelFunction:
        """M(q) = D(q) + diag(J0) [kg·m²] (n, n) of the nominal model."""
        return self._functions.inertia

    @property
    def phi_a(self) -> ModelFunction:
        """Φa(q, q̇d, q̈d) of eq. (4) (n, Σm_i): Φa·α_a = rnea(q, q̇d, q̈d)."""
        return self._functions.phi_a

    @property
    def phi_a_dot(self) -> ModelFunction:
        """Φ̇a(q, q̇, q̇d, q̈d, qd⁽³⁾) (n, Σm_i) (it needs q̇: for laws that declare it)."""
        return self._functions.phi_a_dot

    @cached_property
    def friction(self):
        """The nominal joint friction (:class:`~rledctl.model.friction.JointFriction`): the
        regressor's nominal (``controller.friction`` values, or the estimate ``identify``
        wrote) or the robot file's ``<dynamics damping friction>``. The law's friction
        columns are ``friction_columns(ops, r["qd_dot"], ctx.regressor.friction_terms,
        1 / ctx.regressor.friction_smoothing)`` (:mod:`rledctl.model.friction`); they are
        already in :attr:`phi_a` and :attr:`alpha_ak` when the regressor has them."""
        nominal = getattr(self.regressor, "nominal_friction", None)
        if nominal is not None:
            return nominal
        return JointFriction.build(
            self.robot.n, viscous=self.robot.joint_damping, coulomb=self.robot.joint_friction
        )

    @cached_property
    def alpha_a(self) -> np.ndarray:
        """α_a of eq. (4) for the nominal model (Σm_i,): Φa(q, v, a)·α_a = rnea(q, v, a)."""
        return np.asarray(self.regressor.alpha_a(self.robot, self.nominal), float)

    @cached_property
    def alpha_ak(self) -> np.ndarray:
        """α_ak = K_Na⁻¹ α_a of eq. (5), nominal (Σm_i,): Φa·α_ak is the current [A] whose
        torque K_N0·I is the nominal rnea."""
        return np.asarray(self.regressor.alpha_ak(self.robot, self.nominal), float)


LawFactory = Callable[[dict[str, Any], LawContext], Law]


def _embedded_current(make: Callable[..., Law], options: tuple[str, ...] = ()) -> LawFactory:
    """The factory of a law of the hybrid family: ``make(regressor, actuators, HybridGains,
    trajectory, Ts, robot, **options)``, the named ``options`` taken out of the gains."""

    def factory(gains: dict[str, Any], ctx: LawContext) -> Law:
        gains = dict(gains)
        extra = {k: gains.pop(k) for k in options if k in gains}
        hybrid_gains = HybridGains.from_dict(gains)
        return make(
            ctx.regressor, ctx.actuators, hybrid_gains, ctx.trajectory, ctx.Ts, ctx.robot, **extra
        )

    return factory


def _computed_torque(gains: dict[str, Any], ctx: LawContext) -> Law:
    known = {"Kp", "Kd", "current_bandwidth", "saturate_voltage"}
    for key in gains:
        if key not in known:
            raise ConfigError(
                f"computed_torque.{key}: unknown gain (known: {', '.join(sorted(known))})"
            )
    robot = ctx.robot if ctx.plant is None else replace(ctx.robot, model=ctx.plant.model)
    if ctx.plant is not None:  # full knowledge: the plant's friction, as it simulates it
        friction = ctx.plant.friction_model
        smoothing = ctx.plant.deviations.coulomb_smoothing
    else:
        friction, smoothing = ctx.friction, MIN_SMOOTHING
    return ComputedTorque(
        robot,
        ctx.actuators,
        ctx.trajectory,
        ctx.Ts,
        friction=friction,
        friction_smoothing=smoothing,
        **gains,
    )


_LAWS: dict[str, LawFactory] = {
    "hybrid": _embedded_current(HybridAdaptiveRobust),
    "su1995": _embedded_current(Su1995, ("velocity",)),
    "computed_torque": _computed_torque,
    "hybrid_fixed": _embedded_current(hybrid_fixed),
}
_BUILTIN = frozenset(_LAWS)


def register_law(name: str, factory: LawFactory | None = None, *, replace: bool = False):
    """Register ``factory(gains, ctx) -> Law`` under ``name`` (also usable as a decorator).

    Re-registering a name (a notebook cell run twice) replaces it; the built-in names are
    protected unless ``replace=True``.

    Raises:
        ConfigError: the name is empty or a built-in one.
    """

    def add(f: LawFactory) -> LawFactory:
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(f"register_law: a law needs a non-empty name, got {name!r}")
        if name in _BUILTIN and not replace:
            raise ConfigError(
                f"register_law: '{name}' is a built-in law (replace=True to override)"
            )
        if not callable(f):
            raise ConfigError(f"register_law('{name}'): the factory must be callable")
        _LAWS[name] = f
        return f

    return add if factory is None else add(factory)


def available_laws() -> tuple[str, ...]:
    """The registered law names, built-in first."""
    return tuple(_LAWS)


def build_law(name: str, gains: Mapping[str, Any] | None, ctx: LawContext) -> Law:
    """The law ``name`` built by its factory from a gains mapping, its ``initial_state()`` and
    ``parameters()`` called once (so that a user's error there shows here, with its line).

    Raises:
        ConfigError: unknown name, the factory did not return a :class:`Law`, or a user's
            factory, ``initial_state()`` or ``parameters()`` failed (one line naming the
            user's file and line: :func:`~rledctl.control.law.user_error`).
    """
    factory = _LAWS.get(name)
    if factory is None:
        raise ConfigError(f"unknown controller '{name}' (available: {', '.join(_LAWS)})")
    law = _located(f"controller '{name}' factory", factory, dict(gains or {}), ctx)
    if not isinstance(law, Law):
        raise ConfigError(
            f"controller '{name}': its factory returned {type(law).__name__}, not a Law"
        )
    for method in ("initial_state", "parameters"):
        _located(f"law '{law.name}' {method}()", getattr(law, method))
    return law


def _located(what: str, fn: Callable, *args: Any) -> Any:
    """``fn(*args)``; an error in a user's file is one line with that file and line."""
    try:
        return fn(*args)
    except RledError:
        raise
    except Exception as exc:
        error = user_error(what, exc)
        if error is None:
            raise
        raise error from exc


def build_controller(
    name: str,
    gains: Mapping[str, Any] | None,
    *,
    regressor,
    actuators,
    trajectory,
    Ts: float,
    robot,
    plant=None,
) -> Law:
    """:func:`build_law` with the context spelled out (what a scenario builds)."""
    ctx = LawContext(robot, regressor, actuators, trajectory, Ts, plant)
    return build_law(name, gains, ctx)


#: Imported plugins: a file's path → (the stamps of its files, the module), re-imported when
#: the file or a sibling it imported changes (:func:`_plugin_stamps`); a module name → module.
_PLUGINS: LRUCache[Any] = memo_table("control.registry.plugins", 64)


def load_plugin(spec: str, base_dir: str | Path | None = None):
    """Import the Python file or module ``spec`` (once while its files are unchanged), so
    the laws it registers exist.

    A path ending in ``.py`` is relative to ``base_dir`` (the directory of the scenario or
    controller file that names it; default the working directory). The file is imported as
    a module of a package made of its own folder, so it imports the modules beside it
    relatively (``from .helpers import gravity_pd``), and two plugin folders never share a
    sibling's module by name. Anything else is a module name on ``sys.path``.

    Raises:
        ConfigError: the file or module is missing or fails to import (one line).
    """
    if spec.endswith(".py"):
        path = Path(spec)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        path = path.resolve()
        key = str(path)
        if not path.is_file():
            raise ConfigError(f"controller plugin {path}: file not found")
        package = _folder_package(path.parent)
        hit = _PLUGINS.get(key)
        if hit is not None:
            stamps, module = hit
            if stamps == _plugin_stamps(path, package):
                return module
            _forget_package_modules(package)  # edited: the plugin and its siblings again
            for f, _digest in stamps:  # their bytecode too: Python's pyc check is by the
                # source's whole-second mtime and size, blind to a same-size edit within it
                with contextlib.suppress(OSError, ValueError):
                    Path(importlib.util.cache_from_source(f)).unlink()
        mod_name = f"{package}.{path.stem}"
        module_spec = importlib.util.spec_from_file_location(mod_name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        try:
            module_spec.loader.exec_module(module)
        except Exception as exc:  # a user's file: its error is the message, with its line
            del sys.modules[mod_name]
            hint = ""
            missing = getattr(exc, "name", None)
            if isinstance(exc, ModuleNotFoundError) and missing:
                if (path.parent / f"{missing}.py").is_file():
                    hint = (
                        f" (a plugin imports the modules beside it relatively: "
                        f"from .{missing} import ...)"
                    )
            raise _plugin_error(path, exc, hint) from exc
        _PLUGINS.put(key, (_plugin_stamps(path, package), module))
        return module
    if spec in _PLUGINS:
        return _PLUGINS.get(spec)
    try:
        module = importlib.import_module(spec)
    except ImportError as exc:
        if exc.name == spec:  # not found (rather than an import inside it failing)
            raise ConfigError(f"controller plugin '{spec}': {exc}") from None
        raise _plugin_error(spec, exc) from exc
    except Exception as exc:
        raise _plugin_error(spec, exc) from exc
    _PLUGINS.put(spec, module)
    return module


def _plugin_stamps(path: Path, package: str) -> tuple:
    """(file, SHA-256 of its bytes) of a plugin file and of the modules of its folder's
    package imported so far (its siblings): what its entry of ``_PLUGINS`` is valid for (by
    content: a same-size edit within the file system's timestamp granularity counts)."""
    files = {str(path)}
    prefix = package + "."
    for name, module in list(sys.modules.items()):
        if name.startswith(prefix) and getattr(module, "__file__", None):
            files.add(module.__file__)
    stamps = []
    for f in sorted(files):
        try:
            digest = hashlib.sha256(Path(f).read_bytes()).hexdigest()
        except OSError:
            digest = None
        stamps.append((f, digest))
    return tuple(stamps)


def _forget_package_modules(package: str) -> None:
    """Drop the modules of a plugin folder's package from ``sys.modules`` (not the package),
    so that an edited plugin and the siblings it imports are imported again."""
    prefix = package + "."
    for name in [n for n in sys.modules if n.startswith(prefix)]:
        del sys.modules[name]


def _plugin_error(path, exc: BaseException, hint: str = "") -> ConfigError:
    """The one line of a plugin that failed to import: ``controller plugin <file>:<line>:
    <Type>: <message>`` at the last frame in the user's files (the plugin itself or a module
    it imports), else the plugin's path and the error."""
    located = user_error("controller plugin", exc)
    if located is not None and not isinstance(exc, RledError):
        return ConfigError(f"{located}{hint}")
    return ConfigError(f"controller plugin {path}: {type(exc).__name__}: {exc}{hint}")


def _folder_package(folder: Path) -> str:
    """The name of the package made of a plugin's folder (created once): its modules are
    the folder's files, its ``__init__.py`` (if any) runs first."""
    name = "rledctl_plugin_" + hashlib.sha1(str(folder).encode()).hexdigest()[:12]
    if name in sys.modules:
        return name
    init = folder / "__init__.py"
    if init.is_file():
        spec = importlib.util.spec_from_file_location(
            name, init, submodule_search_locations=[str(folder)]
        )
    else:
        spec = importlib.machinery.ModuleSpec(name, None, is_package=True)
        spec.submodule_search_locations = [str(folder)]
    package = importlib.util.module_from_spec(spec)
    sys.modules[name] = package
    if spec.loader is not None:
        try:
            spec.loader.exec_module(package)
        except Exception as exc:
            del sys.modules[name]
            raise _plugin_error(init, exc) from exc
    return name
