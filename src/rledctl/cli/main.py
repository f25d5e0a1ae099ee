"""The ``rledctl`` command: a thin shell over the Python API.

Every subcommand is one :class:`Command` in :data:`COMMANDS` (its name, help, a
function adding its arguments and a function running it and returning the exit
code); each lives in its own module of :mod:`rledctl.cli` (``robots``, ``regressor``,
``simulate``, ``animate``, ``check``, ``tune``, ``excite``, ``identify``, ``compare``, ``sweep``,
``bench``, ``cache``) as ``configure(parser)`` and ``run(args)``, sharing
:mod:`rledctl.cli.common`.

Exit codes: 0 success; 1 a check failed (``regressor --check``), a simulation diverged,
or an internal error; 2 a user error (bad option, unknown robot, unreadable file, out of
memory: one line ``rledctl: error: ...`` on stderr, no traceback; ``--debug`` re-raises);
3 / 4 a sweep with diverged points / points that could not run (:mod:`rledctl.cli.sweep`);
130 interrupted; 141 stdout closed early.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from rledctl.cli import (
    animate,
    bench,
    cache,
    check,
    compare,
    excite,
    export,
    identify,
    init,
    regressor,
    robots,
    simulate,
    sweep,
    tune,
)
from rledctl.errors import Notice, RledError
from rledctl.formats import one_line

__all__ = ["COMMANDS", "Command", "build_parser", "main"]


@dataclass(frozen=True)
class Command:
    """One subcommand: ``configure`` adds its arguments, ``run`` returns the exit code."""

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


#: The subcommands, in ``--help`` order.
COMMANDS: tuple[Command, ...] = (
    Command("robots", "list the bundled robots and the zoo arms", robots.configure, robots.run),
    Command(
        "regressor",
        "derive the augmented regressor of a robot and optionally check it",
        regressor.configure,
        regressor.run,
    ),
    Command(
        "simulate",
        "run a closed-loop simulation (no arguments: the paper's canonical case)",
        simulate.configure,
        simulate.run,
    ),
    Command(
        "animate",
        "the 3D animation of a saved run: RESULT_DIR/animation.html (one offline file)",
        animate.configure,
        animate.run,
    ),
    Command(
        "check",
        "validate a scenario: the theorem's conditions and the sampled-data stability",
        check.configure,
        check.run,
    ),
    Command(
        "init",
        "write a sized actuator template and a gains: auto scenario for an arm",
        init.configure,
        init.run,
    ),
    Command(
        "identify",
        "identify the electrics and α_ak from logs: the controller's α̂(0), Π and δ̂(0)",
        identify.configure,
        identify.run,
    ),
    Command(
        "tune",
        "search the gains beyond gains: auto (certified, then simulated): a tuned scenario",
        tune.configure,
        tune.run,
    ),
    Command(
        "excite",
        "an optimised excitation trajectory for identification (limits checked by simulation)",
        excite.configure,
        excite.run,
    ),
    Command(
        "compare",
        "the redesign against the baselines on a scenario",
        compare.configure,
        compare.run,
    ),
    Command(
        "sweep",
        "gain / robustness sweep on Dask: SWEEP.yaml → results table, Pareto front",
        sweep.configure,
        sweep.run,
    ),
    Command("export", "the controller as C99 for a real-time loop", export.configure, export.run),
    Command("bench", "benchmark the symbolic pass against Pinocchio", bench.configure, bench.run),
    Command("cache", "the code-generation cache: info or clear", cache.configure, cache.run),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rledctl`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage error (2), --help or --version (0): argparse printed it
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        with warnings.catch_warnings(), _sigterm_as_interrupt():
            warnings.showwarning = _one_line_warning
            return args.func(args)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("rledctl: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (`rledctl ... | head`): not an error
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except MemoryError:
        if args.debug:
            raise
        print(
            "rledctl: error: out of memory (a shorter simulation.duration, a larger Ts or "
            "log_every, or fewer sweep workers need less)",
            file=sys.stderr,
        )
        return 2
    except Exception as exc:
        if args.debug:
            raise
        if _is_user_error(exc):
            print(f"rledctl: error: {one_line(_user_message(exc))}", file=sys.stderr)
            return 2
        print(
            f"rledctl: internal error: {type(exc).__name__}: {one_line(str(exc))} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with one subparser per entry of :data:`COMMANDS`."""
    from rledctl import __version__

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,  # so that a subcommand does not reset the global flag
        help="show the full traceback of an error",
    )
    parser = argparse.ArgumentParser(
        prog="rledctl",
        description="Hybrid adaptive/robust velocity-free control of RLED robot arms.",
    )
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    parser.add_argument("--version", action="version", version=f"rledctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in COMMANDS:
        p = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help, parents=[common])
        cmd.configure(p)
        p.set_defaults(func=cmd.run)
    return parser


# --------------------------------------------------------------------------- errors


def _is_user_error(exc: BaseException) -> bool:
    """A bad input rather than a bug: rledctl's errors, the OS's (missing, unreadable,
    unwritable files), text that is not UTF-8 and YAML errors."""
    if isinstance(exc, (RledError, OSError, UnicodeError)):
        return True
    try:
        import yaml
    except ImportError:  # pragma: no cover - pyyaml is a dependency
        return False
    return isinstance(exc, yaml.YAMLError)


def _user_message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return str(exc) or type(exc).__name__


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    kind = "note" if issubclass(category, Notice) else "warning"
    print(f"rledctl: {kind}: {one_line(str(message))}", file=sys.stderr)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt while a command runs (so a run stopped by a job
    scheduler saves what it simulated, as Ctrl-C does); the previous handler afterwards."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
