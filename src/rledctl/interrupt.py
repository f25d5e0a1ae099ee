"""Interrupts: Ctrl-C (SIGINT) and SIGTERM stop any rledctl command at once, with one line.

The command line (:func:`rledctl.cli.main.main`) enters :func:`handling` as its first
statement, before it imports anything heavy; from then on

- SIGINT raises :class:`KeyboardInterrupt` and SIGTERM raises :class:`Terminated` (a
  ``KeyboardInterrupt``, so every ``except KeyboardInterrupt`` — a run keeping its partial
  result, ``subprocess`` killing a child — treats both alike) in the main thread, wherever it
  is: an import, the scenario build, a check, code generation, a run, a save, a sweep;
  the first signal is remembered (:func:`received`) and the command exits with
  :func:`exit_code` (128 + the signal: 130 for SIGINT, 143 for SIGTERM);
- an interrupt that something swallows (a library's ``except BaseException`` around an
  optional import — trimesh has many —, a C extension turning it into another error) is
  raised again every :data:`REDELIVER_EVERY` s (SIGALRM) until it ends the command: never
  while an exception handler or ``finally`` block is handling it, never once a run has
  taken it to return its partial result (:func:`keep_partial`);
- while the interrupt unwinds the command (``finally`` blocks: a compiler killed, Dask's
  workers stopped, a temporary directory removed), further signals are ignored, so the
  clean-up is not cut short; one arriving :data:`STUCK_AFTER` s after the first, while the
  command has still not ended, ends the process at once (:func:`os._exit`, the one line);
- inside :func:`saving` (``rledctl simulate`` saving the partial result of an interrupted
  run, after saying so) the next signal raises again: "Ctrl-C again to stop without it";
- inside :func:`deferred` (renaming a finished result into place, removing a temporary
  directory) a signal is held until the block ends, then raised: such a step completes or
  does not start (also outside the command line, for Ctrl-C in a notebook).

A run interrupted by a signal returns its partial result (``status = "interrupted"``) only
where that result is asked for (:func:`keep_partial`, which the backends ask): inside
:func:`partial_runs` (``rledctl simulate``'s run; ``simulate(..., keep_partial=True)`` in the
Python API). Anywhere else — a script's or a notebook's loop of runs, a check's probe, a
tuning candidate, a comparison, a sweep — the interrupt propagates (a caller's loop stops;
the command ends). Studies that run simulations as steps of a larger computation are
``@partial_runs(False)``, so that a caller's ``partial_runs()`` does not reach their steps.
Code that reports an interrupt it caught calls :func:`accept` (no re-delivery); :func:`check`
raises a received interrupt after a call that may have swallowed it; :func:`import_module`
imports a library that swallows interrupts in its own imports (:data:`SWALLOWED_IMPORTS`:
trimesh, through yourdfpy) without losing one.

:func:`run_process` runs an external program (gcc, make) in its own process group and kills
the whole group when interrupted, so no compiler outlives rledctl. :func:`phase` marks a
command's named moments (:data:`PHASES`) for the observers a caller adds
(:func:`add_phase_observer`; ``tests/test_interrupt.py`` waits there to signal at exactly
that moment; no environment variable is read). docs/interrupts.md describes the behaviour
a user sees.

This module imports only the standard library (``signal``, ``os``, ``sys``, ``time``,
``contextlib``, ``contextvars``): it is loaded before everything else.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

__all__ = [
    "REDELIVER_EVERY",
    "SIGNALS",
    "STUCK_AFTER",
    "SWALLOWED_IMPORTS",
    "PHASES",
    "Terminated",
    "accept",
    "check",
    "deferred",
    "exit_code",
    "exit_on_signal",
    "handling",
    "import_module",
    "keep_partial",
    "keeps_partial_runs",
    "partial_runs",
    "received",
    "run_process",
    "saving",
    "add_phase_observer",
    "phase",
]

#: The signals :func:`handling` turns into an interrupt.
SIGNALS: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)

#: Seconds after the first signal from which another one ends a command that has not ended
#: yet at once (its clean-up is stuck), without waiting for it.
STUCK_AFTER = 2.0

#: Seconds between re-deliveries of an interrupt that did not end the command (swallowed).
REDELIVER_EVERY = 0.25


class Terminated(KeyboardInterrupt):
    """Raised by SIGTERM while :func:`handling` is active (a job scheduler, ``kill``).

    A :class:`KeyboardInterrupt`, so that what handles Ctrl-C handles SIGTERM alike; the
    command exits with 143 (:func:`exit_code`)."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


# ----------------------------------------------------------------------------- state
# Signal handlers run in the main thread only; this state is the main thread's.

_installed = 0  # depth of handling()
_received: int | None = None  # the first signal of the command
_first_at = 0.0  # time.monotonic() of it
_unwinding = False  # an interrupt was raised: further signals are ignored ...
_saving = 0  # ... except inside saving()
_defer_depth = 0  # inside deferred(): signals are held ...
_pending: int | None = None  # ... here
_accepted = False  # the interrupt is handled (reported, or a run kept its partial result)
_alarm: list[Any] = []  # SIGALRM's previous handler while re-delivery is armed
_children: set[int] = set()  # process groups of run_process() children still running

_KEEP: contextvars.ContextVar[bool | None] = contextvars.ContextVar("keep_partial", default=None)


def _exception(signum: int) -> KeyboardInterrupt:
    return Terminated(signum) if signum == signal.SIGTERM else KeyboardInterrupt()


def _on_signal(signum: int, frame: Any) -> None:
    """The handler of :data:`SIGNALS` while :func:`handling` is active."""
    global _received, _first_at, _unwinding, _pending, _accepted
    now = time.monotonic()
    if _received is None:
        _received, _first_at = signum, now
    if _defer_depth:
        if _pending is None:
            _pending = signum
        return
    if _unwinding and not _saving:
        if now - _first_at >= STUCK_AFTER:
            _exit_now()
        return
    _unwinding, _accepted = True, False
    _arm_redelivery()
    raise _exception(signum)


def _arm_redelivery() -> None:
    """Start re-delivering the interrupt (SIGALRM every :data:`REDELIVER_EVERY` s), unless
    SIGALRM is someone else's or re-delivery is already armed."""
    if _alarm or _accepted or not hasattr(signal, "setitimer"):
        return
    try:
        previous = signal.getsignal(signal.SIGALRM)
        if previous not in (signal.SIG_DFL, None):
            return  # a test runner's timeout, a user's alarm: not ours
        signal.signal(signal.SIGALRM, _on_alarm)
        _alarm.append(previous)
        signal.setitimer(signal.ITIMER_REAL, REDELIVER_EVERY, REDELIVER_EVERY)
    except (ValueError, OSError):  # not the main thread
        pass


def _disarm_redelivery() -> None:
    if not _alarm:
        return
    with contextlib.suppress(ValueError, OSError):
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, _alarm[0] or signal.SIG_DFL)
    _alarm.clear()


def _on_alarm(signum: int, frame: Any) -> None:
    """Raise the interrupt again if it was swallowed: not while it is being handled (an
    ``except``/``finally``/``__exit__`` is running with it), held or taken."""
    if _accepted or _saving or _defer_depth or _received is None:
        return
    if isinstance(sys.exc_info()[1], KeyboardInterrupt):
        return
    raise _exception(_received)


def accept() -> None:
    """The interrupt is handled (the command reports it now): stop re-delivering it."""
    global _accepted
    _accepted = True
    _disarm_redelivery()


def keep_partial() -> bool:
    """For a run that caught an interrupt: True when it is to return its partial result
    (:func:`keeps_partial_runs`; the interrupt is then taken: :func:`accept`), False when
    it is to re-raise it."""
    if not keeps_partial_runs():
        return False
    if _installed:
        accept()
    return True


def _exit_now() -> None:
    """End the process at once: the one line, the children killed, ``os._exit``."""
    with contextlib.suppress(OSError):
        os.write(2, b"rledctl: interrupted\n")
    for pgid in list(_children):
        with contextlib.suppress(OSError):
            os.killpg(pgid, signal.SIGKILL)
    mp = sys.modules.get("multiprocessing")
    if mp is not None:  # Dask's worker processes
        for child in mp.active_children():
            with contextlib.suppress(Exception):
                child.kill()
    os._exit(exit_code())


@contextlib.contextmanager
def handling() -> Iterator[None]:
    """SIGINT and SIGTERM handled as the module docstring says while the block runs (the
    previous handlers and state afterwards). A signal the process was started ignoring
    (``nohup``, a background job's SIGINT) stays ignored. Outside the main thread: nothing."""
    global _installed, _received, _first_at, _unwinding, _saving, _pending, _accepted
    saved = (_received, _first_at, _unwinding, _saving, _pending, _accepted)
    previous: dict[int, Any] = {}
    for signum in SIGNALS:
        old = signal.getsignal(signum)
        if old is signal.SIG_IGN:
            continue
        try:
            signal.signal(signum, _on_signal)
        except ValueError:  # not the main thread: signals are not ours to handle
            break
        previous[signum] = old
    if not previous:
        yield
        return
    _installed += 1
    _received, _first_at, _unwinding, _saving, _pending, _accepted = (
        None,
        0.0,
        False,
        0,
        None,
        False,
    )
    try:
        yield
    finally:
        _disarm_redelivery()
        _installed -= 1
        for signum, old in previous.items():
            signal.signal(signum, signal.SIG_DFL if old is None else old)
        _received, _first_at, _unwinding, _saving, _pending, _accepted = saved


def exit_on_signal() -> None:
    """From now on SIGINT and SIGTERM end the process at once, silently, with 128 + the
    signal (:func:`os._exit`): for the interpreter's shutdown after a command is done, where
    Python's own handler would raise into atexit callbacks and print their tracebacks.
    Signals the process ignores stay ignored; outside the main thread, nothing."""

    def leave(signum: int, frame: Any) -> None:
        os._exit(128 + signum)

    for signum in SIGNALS:
        with contextlib.suppress(ValueError):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                signal.signal(signum, leave)


def received() -> int | None:
    """The first signal the running command received (``signal.SIGINT``/``SIGTERM``), or
    None (none yet, or outside :func:`handling`)."""
    return _received


def exit_code() -> int:
    """The exit code of an interrupted command: 128 + the signal received (130 for SIGINT,
    143 for SIGTERM); 130 for a ``KeyboardInterrupt`` no signal of ours raised."""
    return 128 + (_received or signal.SIGINT)


# ----------------------------------------------------------------------------- partial runs


@contextlib.contextmanager
def partial_runs(keep: bool = True) -> Iterator[None]:
    """Inside, a run interrupted by a signal returns its partial result (``keep``) or lets
    the interrupt propagate (``keep=False``); also a decorator (``@partial_runs(False)``)."""
    token = _KEEP.set(keep)
    try:
        yield
    finally:
        _KEEP.reset(token)


def keeps_partial_runs() -> bool:
    """Whether a run interrupted now returns its partial result (``status =
    "interrupted"``) rather than re-raising: the innermost :func:`partial_runs`; outside
    any, False (the interrupt propagates, in the Python API as on the command line)."""
    return bool(_KEEP.get())


@contextlib.contextmanager
def saving() -> Iterator[None]:
    """A save the user was told a further signal stops: inside, the next signal raises
    even while an earlier interrupt unwinds (outside :func:`handling`: nothing)."""
    global _saving
    _saving += 1
    try:
        yield
    finally:
        _saving -= 1


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT/SIGTERM while the block runs and raise the interrupt when it ends.

    For steps that must complete or not start: renaming a finished result into place,
    removing a temporary directory. Outside :func:`handling` (the Python API, main thread)
    SIGINT is held the same way when Python's default handler is in place."""
    global _defer_depth, _pending
    library: dict[str, Any] | None = None
    if not _installed:
        library = {}
        with contextlib.suppress(ValueError):  # not the main thread: nothing to hold
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:

                def hold(signum: int, frame: Any) -> None:
                    library.setdefault("signum", signum)

                signal.signal(signal.SIGINT, hold)
                library["restore"] = signal.default_int_handler
    _defer_depth += 1
    try:
        yield
    finally:
        _defer_depth -= 1
        if library is not None:
            if "restore" in library:
                signal.signal(signal.SIGINT, library["restore"])
            if "signum" in library:
                raise KeyboardInterrupt
        elif _defer_depth == 0 and _pending is not None:
            signum, _pending = _pending, None
            _raise_held(signum)


def _raise_held(signum: int) -> None:
    global _unwinding, _accepted
    if _unwinding and not _saving:
        return  # already unwinding: this signal is one of those ignored
    _unwinding, _accepted = True, False
    _arm_redelivery()
    raise _exception(signum)


def check() -> None:
    """Raise the interrupt now if one was received and not taken (after a library call that
    may have swallowed it); otherwise nothing."""
    if _received is not None and _installed and not _accepted and not _defer_depth:
        if not isinstance(sys.exc_info()[1], KeyboardInterrupt):
            raise _exception(_received)


#: What a module imports inside ``except BaseException`` blocks (an interrupt there is
#: taken for a missing optional package and swallowed): trimesh, which yourdfpy imports,
#: wraps every soft dependency so. :func:`import_module` imports these first.
SWALLOWED_IMPORTS: dict[str, tuple[str, ...]] = {
    "trimesh": (
        "scipy.spatial",
        "scipy.optimize",
        "scipy.sparse",
        "networkx",
        "PIL.Image",
        "shapely.geometry",
        "rtree.index",
        "lxml.etree",
        "xxhash",
        "embreex",
        "manifold3d",
        "svg.path",
    ),
}
SWALLOWED_IMPORTS["yourdfpy"] = SWALLOWED_IMPORTS["trimesh"]


def import_module(name: str):
    """``importlib.import_module(name)``, interruptible: first the modules ``name`` imports
    inside ``except BaseException`` blocks (:data:`SWALLOWED_IMPORTS`; those not installed
    are skipped), so that a Ctrl-C meanwhile is raised out of them, not swallowed (the
    wrapped imports are then only look-ups); :func:`check` afterwards."""
    import importlib

    for dependency in SWALLOWED_IMPORTS.get(name, ()):
        try:
            importlib.import_module(dependency)
        except ImportError:
            pass
    module = importlib.import_module(name)
    check()
    return module


# ----------------------------------------------------------------------------- processes


def run_process(
    args: Sequence[str],
    *,
    check: bool = False,
    timeout: float | None = None,
    text: bool = True,
    **popen: Any,
):
    """``subprocess.run(args, capture_output=True, ...)`` with the child in its own process
    group, killed as a group (the compiler driver and its cc1/as, make and its jobs) and
    waited for when the call is interrupted or times out: no child outlives rledctl.

    Returns the :class:`subprocess.CompletedProcess` (stdout/stderr captured); raises
    :class:`subprocess.CalledProcessError` with ``check`` when the exit code is non-zero,
    :class:`subprocess.TimeoutExpired` after ``timeout`` s, :class:`OSError` when the
    program cannot be started.
    """
    import subprocess

    popen.setdefault("stdin", subprocess.DEVNULL)
    proc = subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=text,
        start_new_session=True,  # its own process group: killed with its children below
        **popen,
    )
    # its own group does not get the terminal's Ctrl-C: CPython's 0.25 s grace for the child
    # to exit on that signal before the interrupt propagates is only a delay here
    proc._sigint_wait_secs = 0.0
    _children.add(proc.pid)
    try:
        with proc:
            try:
                out, err = proc.communicate(timeout=timeout)
            except BaseException:
                with deferred():  # killed and reaped, even if a signal comes meanwhile
                    with contextlib.suppress(OSError):
                        os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
                raise
    finally:
        _children.discard(proc.pid)
    if check and proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, args, out, err)
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


# ----------------------------------------------------------------------------- phases

#: The named moments of a command (:func:`phase`): a robot loads, a scenario builds, the
#: quick check runs, a run's python / compiled samples go, a result is saved.
PHASES = ("robot", "build", "check", "python-run", "compiled-run", "save")

_phase_observers: list[Callable[[str], None]] = []


def add_phase_observer(observer: Callable[[str], None]) -> Callable[[], None]:
    """Call ``observer(name)`` at every :func:`phase` of this process; returns its remover.

    The one seam through which a caller watches a command's progress (``tests/
    test_interrupt.py`` registers one that waits at a phase so a signal lands exactly
    there; ``tests/phase_driver.py`` is that observer). Nothing in rledctl registers one."""
    _phase_observers.append(observer)

    def remove() -> None:
        with contextlib.suppress(ValueError):
            _phase_observers.remove(observer)

    return remove


def phase(name: str) -> None:
    """The command reaches the moment ``name`` (one of :data:`PHASES`): tell the observers.

    Without observers (always, unless a caller added one) it does nothing."""
    for observer in tuple(_phase_observers):
        observer(name)
