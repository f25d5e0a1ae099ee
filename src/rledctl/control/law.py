"""A control law, written once: the discrete-time map both backends run.

A law is a pure sampled-data map. At every sample t_k = k·Ts it receives

- ``x``: its own state (a mapping: field name → vector), as it left it at sample k − 1
  (at sample 0, :meth:`Law.initial_state`);
- ``y``: the measurements it *declares* in :attr:`Law.inputs` and nothing else —
  ``("q", "I")`` for the redesign (joint positions [rad] and motor currents [A]);
  ``"q_dot"`` (the plant's joint velocity [rad/s]) only for laws that say they measure it;
- ``r``: the reference at t_k: ``t`` [s], ``q_d`` [rad], ``qd_dot`` [rad/s],
  ``qd_ddot`` [rad/s²], ``qd_dddot`` [rad/s³];
- ``p``: its parameters (a mapping: name → vector, :meth:`Law.parameters`), numbers that
  are inputs of the generated code, so a sweep over gains reuses one compiled library;
- ``first``: 1 at sample 0 (initialise from the first measurement, no update), 0 after;

and returns ``(u, signals, x_next)``: the voltage u_k (n,) [V] held over [t_k, t_k+1),
the signals of the sample (``"I_d"`` (n,) [A] always; ``"alpha_hat"`` and ``"delta_hat"``
when the law has them; anything else it wants to expose) and its next state.

``update`` is written against :mod:`rledctl.ops`, so the python backend evaluates it
with NumPy and the compiled backend traces it with CasADi into C: one law, both backends.
Velocity-freeness is machine-checked in both: ``y`` holds only the declared inputs (reading
another is a :class:`~rledctl.errors.ConfigError`), and the traced function has no other
input (CasADi refuses a function with free symbols).

A law keeps no state of its own (its evolving quantities are x, passed in and returned):
both backends enforce it (:func:`checked_update`: a law whose ``update`` writes to one of its
attributes is refused with one line naming it, where it is traced and where NumPy steps it).
An error that comes from a user's law — its ``update`` on either backend, its
``parameters()``, its factory, its plugin's import — is one line naming the user's file and
line (:func:`user_error`); Python control flow on a traced symbol (``if x > 0:``) is refused
with that line and ``ops.where`` as the way.

To run one sample by sample from Python (tests, notebooks), :class:`LawStepper` — the one
adapter — wraps it in the :class:`~rledctl.control.controller.Controller` protocol:
``LawStepper(law).reset(t0, q0, I0)``, ``step(t, q, I)``, ``log()`` and ``state``, with NumPy
on the law's trajectory. Arbitrary Python controllers that are not laws implement that
protocol directly and run on the python backend only.
"""

from __future__ import annotations

import functools
import inspect
import os
import re
import sys
import sysconfig
import traceback
from abc import ABC, abstractmethod
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rledctl.errors import ConfigError, RledError
from rledctl.ops import NUMPY, Ops

__all__ = [
    "INPUTS",
    "REFERENCE",
    "Law",
    "LawState",
    "LawStepper",
    "Inputs",
    "check_layout",
    "checked_update",
    "docstring_fields",
    "user_error",
]

#: What the loop can measure, in this order: q [rad], I [A], q̇ [rad/s] (the plant's own).
INPUTS = ("q", "I", "q_dot")
#: The reference a law receives at each sample.
REFERENCE = ("t", "q_d", "qd_dot", "qd_ddot", "qd_dddot")


class Inputs(Mapping):
    """The measurements of one sample, restricted to what the law declared.

    Reading an undeclared input (``y["q_dot"]`` in a law declaring ``("q", "I")``) raises a
    one-line :class:`~rledctl.errors.ConfigError`: the velocity-free proof on both backends.
    """

    def __init__(self, law_name: str, declared: tuple[str, ...], values: Mapping[str, Any]):
        self._name, self._declared = law_name, declared
        self._values = {k: values[k] for k in declared if k in values}

    def __getitem__(self, key: str) -> Any:
        if key not in self._declared:
            raise ConfigError(
                f"law '{self._name}' reads the measurement '{key}' but declares only "
                f"inputs {self._declared}: a law sees only what it declares"
            )
        try:
            return self._values[key]
        except KeyError:
            raise ValueError(f"{self._name}: step() needs {key}_meas") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)


@dataclass(eq=False)
class LawState:
    """The NumPy run of a law through ``reset``/``step`` (its signals readable as attributes).

    Attributes:
        t, k: time [s] and index of the last sample processed (0 for ``reset``'s).
        x: the law's state after that sample (what the next sample receives).
        x_before, first_before: what that sample received (a repeated ``step`` at the same
            sample recomputes from them, advancing nothing).
        signals: the signals of that sample; ``u``: its voltage [V].

    ``state.w_bar``, ``state.I_d``, ... read ``signals`` first, then ``x``.
    """

    t: float
    k: int
    x: dict[str, np.ndarray]
    x_before: dict[str, np.ndarray]
    first_before: float
    signals: dict[str, Any] = field(default_factory=dict)
    u: np.ndarray | None = None

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        d = self.__dict__
        for part in ("signals", "x"):
            if name in d.get(part, {}):
                return d[part][name]
        raise AttributeError(f"LawState has no signal or state field '{name}'")


class Law(ABC):
    """Base of every control law (subclass it; see the module docstring).

    Subclasses set :attr:`name` and :attr:`inputs`, call ``super().__init__(n, Ts)``, and
    implement :meth:`initial_state`, :meth:`parameters` and :meth:`update`. ``trajectory``
    is the q_d a :class:`LawStepper` evaluates (the simulator does not use it: it passes r).

    Attributes:
        name: registry name.
        inputs: the measurements ``update`` reads, a subset of :data:`INPUTS`.
        n: joints; Ts: sample period [s].
        theta_min, theta_max: Π of eq. (11) (p,) for adaptive laws, (0,) otherwise.
    """

    name: str = "law"
    inputs: tuple[str, ...] = ("q", "I")
    trajectory: Any = None

    def __init__(self, n: int, Ts: float):
        Ts = float(Ts)
        if not np.isfinite(Ts) or Ts <= 0.0:
            raise ConfigError(f"{self.name}: sample period Ts must be finite and > 0 s, got {Ts}")
        self.n = int(n)
        self.Ts = Ts
        self.theta_min = np.zeros(0)
        self.theta_max = np.zeros(0)

    @property
    def needs_velocity(self) -> bool:
        """True if the law declares q̇ among its inputs."""
        return "q_dot" in self.inputs

    @abstractmethod
    def initial_state(self) -> dict[str, np.ndarray]:
        """The state fields in order, with the values sample 0 receives (vectors)."""

    @abstractmethod
    def parameters(self) -> dict[str, np.ndarray]:
        """The numeric parameters in order (vectors): inputs of the generated code."""

    def parameter_docs(self) -> dict[str, str]:
        """What each parameter means: name → one line (its unit in brackets), printed beside
        the field in the C export's header and README.

        The default reads the docstrings of :meth:`parameters` (the subclass's first, then
        those it overrides): every line ``name: meaning`` whose name is a parameter (a
        leading ``-`` and backquotes allowed; more deeply indented lines continue it)::

            def parameters(self):
                \"\"\"The law's numbers.

                Kp: position gain per joint [1/s²]
                Kd: velocity gain per joint [1/s]
                \"\"\"

        A parameter with no line is "undocumented" in the export. Override this method to
        compute the texts instead.
        """
        names = set(self.parameters())
        docs: dict[str, str] = {}
        for cls in type(self).__mro__:
            method = cls.__dict__.get("parameters")
            doc = getattr(method, "__doc__", None)
            for name, text in docstring_fields(doc).items():
                if name in names:
                    docs.setdefault(name, text)
        return docs

    @abstractmethod
    def update(
        self,
        ops: Ops,
        x: Mapping[str, Any],
        y: Mapping[str, Any],
        r: Mapping[str, Any],
        p: Mapping[str, Any],
        first: Any,
    ) -> tuple[Any, dict[str, Any], dict[str, Any]]:
        """One sample: ``(u (n,) [V], signals, x_next)`` (module docstring)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, n={self.n}, Ts={self.Ts:g})"


class LawStepper:
    """A law run sample by sample with NumPy: the :class:`~rledctl.control.controller.Controller`
    protocol around a pure law (tests, notebooks, a hand-written loop).

    ``reset(t0, q0, I0)`` evaluates sample 0, ``step(t, q, I[, q_dot])`` each later sample
    (a repeated call at the same sample recomputes it and advances nothing), ``log()`` copies
    the last sample's ``I_des``/``alpha_hat``/``delta_hat``, :attr:`state` holds the run
    (:class:`LawState`: ``state.w_bar``, ``state.I_d``, ... read the signals, then x).
    The reference is ``trajectory`` (default: the law's own).

    A velocity given to a law that does not declare ``"q_dot"`` never reaches it: its
    ``update`` receives only the inputs it declares (:class:`Inputs`).
    """

    def __init__(self, law: Law, trajectory: Any = None):
        self.law = law
        self.trajectory = law.trajectory if trajectory is None else trajectory
        self.state: LawState | None = None
        self._p: dict[str, np.ndarray] = {}

    name = property(lambda self: self.law.name)
    n = property(lambda self: self.law.n)
    Ts = property(lambda self: self.law.Ts)
    inputs = property(lambda self: self.law.inputs)
    needs_velocity = property(lambda self: self.law.needs_velocity)
    theta_min = property(lambda self: self.law.theta_min)
    theta_max = property(lambda self: self.law.theta_max)

    def reset(self, t0: float, q0: np.ndarray, I0: np.ndarray) -> None:
        """Sample 0 at t0 [s] from q0 (n,) [rad] and I0 (n,) [A] (q̇ taken as 0 if declared)."""
        law = self.law
        x0 = {k: np.array(v, dtype=float) for k, v in law.initial_state().items()}
        self._p = {k: np.asarray(v, dtype=float) for k, v in law.parameters().items()}
        self.state = LawState(t=float(t0), k=0, x=x0, x_before=x0, first_before=1.0)
        meas = {"q": self._vector(q0, "q0"), "I": self._vector(I0, "I0"), "q_dot": np.zeros(law.n)}
        self._evaluate(t0, meas, x0, 1.0)
        check_layout(law, self.state.x, x0)

    def step(
        self,
        t: float,
        q_meas: np.ndarray,
        I_meas: np.ndarray,
        q_dot_meas: np.ndarray | None = None,
    ) -> np.ndarray:
        """Voltage u_k (n,) [V] at sample t [s] from q (n,) [rad], I (n,) [A] (and q̇ [rad/s]
        if the law declares it). A repeated call at the same sample advances nothing."""
        s = self._require_state()
        meas = {"q": np.asarray(q_meas, float), "I": np.asarray(I_meas, float)}
        if q_dot_meas is not None:
            meas["q_dot"] = np.asarray(q_dot_meas, float)
        if t - s.t > 0.5 * self.Ts:
            s.t, s.k = float(t), s.k + 1
            return self._evaluate(t, meas, s.x, 0.0)
        return self._evaluate(t, meas, s.x_before, s.first_before)

    def log(self) -> dict[str, np.ndarray]:
        """Copies of ``"I_des"`` (n,) [A], ``"alpha_hat"`` (p,) or (0,), ``"delta_hat"``."""
        sig = self._require_state().signals
        empty = np.zeros(0)
        return {
            "I_des": np.array(sig["I_d"], dtype=float),
            "alpha_hat": np.array(sig.get("alpha_hat", empty), dtype=float),
            "delta_hat": np.array(sig.get("delta_hat", empty), dtype=float),
        }

    def __repr__(self) -> str:
        return f"LawStepper({self.law!r})"

    def _require_state(self) -> LawState:
        if self.state is None:
            raise RuntimeError(f"{self.name}: call reset(t0, q0, I0) before step() or log()")
        return self.state

    def _vector(self, value: Any, what: str) -> np.ndarray:
        a = np.array(value, dtype=float).reshape(-1)
        if a.shape != (self.n,):
            raise ValueError(f"{self.name}: {what} has {a.size} values, expected n = {self.n}")
        return a

    def _evaluate(self, t, meas, x, first) -> np.ndarray:
        law = self.law
        if self.trajectory is None:
            raise RuntimeError(f"{law.name}: stepping a law needs its trajectory")
        q_d, qd_dot, qd_ddot, qd_dddot = self.trajectory.evaluate(t)
        r = {"t": t, "q_d": q_d, "qd_dot": qd_dot, "qd_ddot": qd_ddot, "qd_dddot": qd_dddot}
        y = Inputs(law.name, tuple(law.inputs), meas)
        if self.state.k <= 1:  # the contract, at sample 0 and 1 (a copy of the law's arrays)
            u, signals, x_next = checked_update(law, NUMPY, x, y, r, self._p, first)
        else:
            u, signals, x_next = law.update(NUMPY, x, y, r, self._p, first)
        s = self.state
        s.x_before, s.first_before = x, first
        s.x = {k: np.asarray(v, dtype=float) for k, v in x_next.items()}
        s.signals, s.u = signals, np.asarray(u, dtype=float)
        return s.u


_FIELD = re.compile(r"^(\s*)(?:[-*]\s+)?`{0,2}([A-Za-z_]\w*)`{0,2}\s*:\s+(\S.*)$")


def docstring_fields(doc: str | None) -> dict[str, str]:
    """The ``name: meaning`` lines of a docstring (see :meth:`Law.parameter_docs`): name →
    meaning, with more deeply indented lines after one joined to it."""
    out: dict[str, str] = {}
    current, indent = None, 0
    for line in inspect.cleandoc(doc or "").splitlines():
        m = _FIELD.match(line)
        depth = len(line) - len(line.lstrip())
        if m is not None and (current is None or depth <= indent):
            current, indent = m.group(2), len(m.group(1))
            out.setdefault(current, m.group(3).strip())
        elif current is not None and line.strip() and depth > indent:
            out[current] = f"{out[current]} {line.strip()}"
        else:
            current = None
    return out


def check_layout(law: Law, x_next: Mapping[str, Any], x0: Mapping[str, Any]) -> None:
    """ConfigError unless ``update`` returned exactly the fields of ``initial_state``."""
    if list(x_next) != list(x0):
        raise ConfigError(
            f"law '{law.name}': update returned state fields {list(x_next)} but "
            f"initial_state() declares {list(x0)} (same names, same order)"
        )
    for k, v in x_next.items():
        size = int(np.size(x0[k]))
        got = int(v.numel()) if hasattr(v, "numel") else int(np.size(v))
        if got != size:
            raise ConfigError(f"law '{law.name}': state field '{k}' has {got} values, not {size}")


def checked_update(law: Law, ops: Ops, x, y, r, p, first) -> tuple[Any, dict[str, Any], dict]:
    """``law.update(ops, x, y, r, p, first)`` under the law contract: what it returns, or a
    one-line :class:`~rledctl.errors.ConfigError`

    - when ``update`` writes to the law itself (``self.acc += ...``: an attribute rebound,
      added or deleted, or an array attribute — or an array in a dict attribute — changed in
      place), naming the law and the attribute: a law keeps its state in x (the trace of the
      compiled backend would freeze one sample of it, NumPy would carry it on);
    - when it fails in a user's file (:func:`user_error`: that file and line), and when
      Python control flow meets a traced symbol (CasADi's "truth value" error: use
      ``ops.where``).

    The check copies the law's attributes around one call: both backends call it at the
    samples that check (the trace; NumPy's samples 0 and 1), not at every sample.
    """
    before = _attributes(law)
    try:
        with _guarded(law):
            out = law.update(ops, x, y, r, p, first)
    except _SelfWrite:
        raise
    except Exception as exc:
        error = user_error(f"law '{law.name}' update", exc, traced=getattr(ops, "symbolic", False))
        if error is None:
            raise
        raise error from exc
    written = _written(law, before)
    if written:
        where = _source_line(type(law).update)
        raise ConfigError(
            f"law '{law.name}'{where} writes to itself in update: self.{written} (a law keeps "
            "no state of its own: declare it in initial_state() and return it in x_next)"
        )
    return out


class _SelfWrite(ConfigError):
    """A law's ``update`` set or deleted one of its attributes (:func:`checked_update`)."""


@contextmanager
def _guarded(law: Any) -> Iterator[None]:
    """While the block runs, ``law``'s class is a subclass of its own whose ``__setattr__``
    and ``__delattr__`` raise :class:`_SelfWrite` naming the attribute and the line that
    wrote it (an augmented ``self.acc += ...`` sets the attribute too); a class whose
    instances cannot change class (slots, extension types) runs unguarded."""
    cls = type(law)

    def refuse(self, name, *value):
        caller = sys._getframe(1)
        where = f"{_shown_path(caller.f_code.co_filename)}:{caller.f_lineno}"
        raise _SelfWrite(
            f"law '{law.name}' writes to itself in update: self.{name} ({where}; a law keeps "
            "no state of its own: declare it in initial_state() and return it in x_next)"
        )

    namespace = {"__setattr__": refuse, "__delattr__": refuse, "__module__": cls.__module__}
    namespace["__qualname__"] = cls.__qualname__
    try:
        guard = type(cls.__name__, (cls,), namespace)
        object.__setattr__(law, "__class__", guard)
    except TypeError:
        yield
        return
    try:
        yield
    finally:
        object.__setattr__(law, "__class__", cls)


def _attributes(law: Any) -> dict[str, tuple[int, Any]]:
    """The law's attributes: name → (identity, a copy of an array / of a dict's arrays)."""
    out = {}
    for k, v in vars(law).items():
        if isinstance(v, np.ndarray):
            copy: Any = v.copy()
        elif isinstance(v, dict):
            copy = {
                kk: (id(vv), vv.copy() if isinstance(vv, np.ndarray) else None)
                for kk, vv in v.items()
            }
        else:
            copy = None
        out[k] = (id(v), copy)
    return out


def _written(law: Any, before: dict[str, tuple[int, Any]]) -> str | None:
    """The first attribute ``update`` wrote (rebound, added, deleted or changed in place)."""
    now = vars(law)
    cls = type(law)
    for k in now.keys() - before.keys():  # added: a cached_property's first use is not a write
        if not isinstance(inspect.getattr_static(cls, k, None), functools.cached_property):
            return k
    for k, (ident, copy) in before.items():
        if k not in now or id(now[k]) != ident:
            return k
        v = now[k]
        if isinstance(copy, np.ndarray) and not _same_array(v, copy):
            return k
        if isinstance(copy, dict):
            if v.keys() != copy.keys():
                return f"{k}[...]"
            for kk, (ii, cc) in copy.items():
                if id(v[kk]) != ii or (cc is not None and not _same_array(v[kk], cc)):
                    return f"{k}[{kk!r}]"
    return None


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    try:
        return bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"))
    except TypeError:
        return bool(np.array_equal(a, b))


def user_error(what: str, exc: BaseException, traced: bool = False) -> ConfigError | None:
    """A one-line :class:`~rledctl.errors.ConfigError` for ``exc`` raised in a user's code:
    ``"<what> <file>:<line>: <Type>: <message>"`` at the traceback's last frame in a user's
    file (neither rledctl's, nor the standard library's, nor an installed package's; a
    SyntaxError's own file and line), the file relative to the working directory when inside
    it; an :class:`~rledctl.errors.RledError` keeps its message with ``(<file>:<line>)``
    added. With ``traced`` (a law's ``update`` under CasADi), CasADi's "truth value" error
    says that Python control flow met a symbol and to use ``ops.where``. None when no frame of
    the traceback is a user's (an error of rledctl itself: not rewritten)."""
    where = _user_frame(exc)
    if where is None:
        return None
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, RledError):
        return ConfigError(f"{text} ({where})")
    if traced and "truth value" in str(exc):
        return ConfigError(
            f"{what} {where}: Python control flow on a traced symbol (an if, while, and/or, "
            "bool() or min/max of a value that depends on x, y, r, p or first): the compiled "
            "backend traces update with CasADi symbols; use ops.where(condition, a, b)"
        )
    name = type(exc).__name__
    return ConfigError(f"{what} {where}: {name}: {text}" if text else f"{what} {where}: {name}")


def _user_frame(exc: BaseException) -> str | None:
    """``"<file>:<line>"`` of the last frame of ``exc``'s traceback in a user's file."""
    last = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if _is_user_file(frame.filename):
            last = (frame.filename, frame.lineno)
    if last is None and isinstance(exc, SyntaxError) and exc.filename:
        if _is_user_file(exc.filename):
            last = (exc.filename, exc.lineno)
    if last is None:
        return None
    return f"{_shown_path(last[0])}:{last[1]}"


@functools.cache
def _library_dirs() -> tuple[str, ...]:
    """rledctl's package, the standard library and the installed packages' folders."""
    dirs = {os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}  # src/rledctl
    paths = sysconfig.get_paths()
    for key in ("stdlib", "platstdlib", "purelib", "platlib"):
        if paths.get(key):
            dirs.add(paths[key])
    for prefix in {sys.prefix, sys.base_prefix, sys.exec_prefix}:
        dirs.add(os.path.join(prefix, "lib"))
    return tuple(os.path.realpath(d) + os.sep for d in dirs)


def _is_user_file(filename: str) -> bool:
    if not filename or filename.startswith("<frozen"):
        return False
    if filename.startswith("<"):  # a notebook cell, an exec'd string: the user's
        return True
    path = os.path.realpath(filename)
    return not any(path.startswith(d) for d in _library_dirs())


def _shown_path(filename: str) -> str:
    if filename.startswith("<"):
        return filename
    try:
        rel = os.path.relpath(filename)
    except ValueError:
        return filename
    return filename if rel.startswith(os.pardir) else rel


def _source_line(fn: Any) -> str:
    """`` (<file>:<line>)`` of a function's definition, or "" if unknown."""
    try:
        lines, line = inspect.getsourcelines(fn)
        return f" ({_shown_path(inspect.getsourcefile(fn) or '?')}:{line})"
    except (OSError, TypeError):
        return ""
