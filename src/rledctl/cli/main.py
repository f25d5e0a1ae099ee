"""The ``rledctl`` command: a thin shell over the Python API.

Every subcommand is one :class:`Command` in :data:`COMMANDS` (its name, help and the
module of :mod:`rledctl.cli` that defines it: ``robots``, ``regressor``, ``simulate``,
``animate``, ``check``, ``init``, ``identify``, ``tune``, ``excite``, ``compare``, ``sweep``,
``export``, ``bench``, ``cache``, each with ``configure(parser)`` and ``run(args)``, sharing
:mod:`rledctl.cli.common`).

Interrupts: :func:`main` enters :func:`rledctl.interrupt.handling` as its first statement
and this module imports only the standard library and :mod:`rledctl.interrupt` at import
time (the subcommands' modules, NumPy and the rest are imported inside ``main``), so that
Ctrl-C or SIGTERM at any moment — even while the command is still importing — ends it with
one line on stderr and exit code 130 (SIGINT) / 143 (SIGTERM) (``rledctl simulate`` first
saves the partial result of an interrupted run; docs/interrupts.md).

Exit codes: 0 success; 1 a check failed (``regressor --check``), a simulation diverged,
or an internal error; 2 a user error (bad option, unknown robot, unreadable file, out of
memory: one line ``rledctl: error: ...`` on stderr, no traceback; ``--debug`` re-raises);
3 / 4 a sweep with diverged points / points that could not run (:mod:`rledctl.cli.sweep`);
130 / 143 interrupted by SIGINT / SIGTERM; 141 stdout closed early.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from rledctl import interrupt

__all__ = ["COMMANDS", "Command", "build_parser", "main"]


class Command:
    """One subcommand: ``rledctl.cli.<module>`` defines ``configure(parser)``, which adds its
    arguments, and ``run(args)``, which returns the exit code (imported when needed)."""

    __slots__ = ("name", "help", "module")

    def __init__(self, name: str, help: str, module: str | None = None):
        self.name, self.help, self.module = name, help, module or name

    def load(self):
        """The module ``rledctl.cli.<module>``."""
        import importlib

        return importlib.import_module(f"rledctl.cli.{self.module}")

    def __repr__(self) -> str:
        return f"Command({self.name!r})"


#: The subcommands, in ``--help`` order.
COMMANDS: tuple[Command, ...] = (
    Command("robots", "list the bundled robots and the zoo arms"),
    Command("regressor", "derive the augmented regressor of a robot and optionally check it"),
    Command("simulate", "run a closed-loop simulation (no arguments: the paper's canonical case)"),
    Command(
        "animate", "the 3D animation of a saved run: RESULT_DIR/animation.html (one offline file)"
    ),
    Command(
        "check", "validate a scenario: the theorem's conditions and the sampled-data stability"
    ),
    Command("init", "write a sized actuator template and a gains: auto scenario for an arm"),
    Command(
        "identify", "identify the electrics and α_ak from logs: the controller's α̂(0), Π and δ̂(0)"
    ),
    Command(
        "tune",
        "search the gains beyond gains: auto (certified, then simulated): a tuned scenario",
    ),
    Command(
        "excite",
        "an optimised excitation trajectory for identification (limits checked by simulation)",
    ),
    Command("compare", "the redesign against the baselines on a scenario"),
    Command("sweep", "gain / robustness sweep on Dask: SWEEP.yaml → results table, Pareto front"),
    Command("export", "the controller as C99 for a real-time loop"),
    Command("bench", "benchmark the symbolic pass against Pinocchio"),
    Command("cache", "the code-generation cache: info or clear"),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rledctl`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    Ctrl-C / SIGTERM anywhere inside: one line on stderr, 130 / 143 (module docstring).
    Called for the process's own command line (``argv`` None: the ``rledctl`` script), a
    signal after the command is done ends the exit at once, silently, with 130 / 143."""
    with interrupt.handling():  # first: nothing heavy is imported before it
        debug = "--debug" in (sys.argv[1:] if argv is None else argv)
        try:
            code = _main(argv)
        except KeyboardInterrupt:
            interrupt.accept()  # reported here: not raised again
            if debug:
                raise
            code = _interrupted()
        if argv is None and interrupt.received() is not None:
            # the process exits next, interrupted: skip the interpreter's last garbage
            # collection over the CasADi / Pinocchio object graphs (~0.4 s of exit)
            import gc

            gc.freeze()
    if argv is None:
        interrupt.exit_on_signal()  # the interpreter's shutdown: no traceback from atexit
    return code


def _main(argv: Sequence[str] | None) -> int:
    import contextlib
    import os
    import warnings

    words = list(sys.argv[1:] if argv is None else argv)
    named = next((w for w in words if not w.startswith("-")), None)
    try:  # imports the command's module, hence NumPy & co.
        parser = build_parser(named if named in {c.name for c in COMMANDS} else None)
    except Exception:
        # an interrupt inside a library's import can come out as its ImportError (NumPy
        # wraps whatever its C modules' imports raise): the interrupt is what happened
        if interrupt.received() is not None:
            interrupt.accept()
            return _interrupted()
        raise
    try:
        args = parser.parse_args(words)
    except SystemExit as exc:  # usage error (2), --help or --version (0): argparse printed it
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            return args.func(args)
    except KeyboardInterrupt:
        raise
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
        if interrupt.received() is not None:  # a failure the interrupt caused: no report
            interrupt.accept()
            return _interrupted()
        from rledctl.formats import one_line

        if _is_user_error(exc):
            print(f"rledctl: error: {one_line(_user_message(exc))}", file=sys.stderr)
            return 2
        print(
            f"rledctl: internal error: {type(exc).__name__}: {one_line(str(exc))} "
            "(run with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1


def _interrupted() -> int:
    """The one line of an interrupted command and its exit code (130 SIGINT, 143 SIGTERM)."""
    import signal

    what = " (SIGTERM)" if interrupt.received() == signal.SIGTERM else ""
    try:
        print(f"rledctl: interrupted{what}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr closed: the exit code says it
        pass
    return interrupt.exit_code()


def build_parser(command: str | None = None):
    """The ``argparse.ArgumentParser`` with one subparser per entry of :data:`COMMANDS`.

    Args:
        command: configure only this subcommand's arguments (import only its module: what
            a command line naming it parses the same); the others are listed with their
            help. None: every subcommand, each module imported.
    """
    import argparse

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
        if command is None or cmd.name == command:
            module = cmd.load()
            module.configure(p)
            p.set_defaults(func=module.run)
    return parser


# --------------------------------------------------------------------------- errors


def _is_user_error(exc: BaseException) -> bool:
    """A bad input rather than a bug: rledctl's errors, the OS's (missing, unreadable,
    unwritable files), text that is not UTF-8 and YAML errors."""
    from rledctl.errors import RledError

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
    from rledctl.errors import Notice
    from rledctl.formats import one_line

    kind = "note" if issubclass(category, Notice) else "warning"
    print(f"rledctl: {kind}: {one_line(str(message))}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
