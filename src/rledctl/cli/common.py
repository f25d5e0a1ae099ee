"""What the subcommands share: JSON on stdout, the one table, argument types, old spellings.

In JSON mode a subcommand prints one JSON object on stdout and nothing else:
:func:`quiet_stdout` sends whatever the computation prints to stderr meanwhile. Otherwise
tables are :func:`print_table`'s (the one table format of docs/cli.md) and numbers are
:func:`rledctl.formats.format_value`'s (the one number formatter). An option of an earlier
release is either refused with the names that replace it (:func:`add_renamed_option`: a bare
``--seed``, which meant different things) or kept as a hidden alias of its new name that says
so in one line (:func:`add_deprecated_alias`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from contextlib import nullcontext, redirect_stdout

from rledctl.formats import jsonable

__all__ = [
    "add_deprecated_alias",
    "add_options",
    "add_switches",
    "add_renamed_option",
    "deprecated",
    "positive_float",
    "positive_int",
    "print_json",
    "print_table",
    "quiet_stdout",
]


def print_json(obj) -> None:
    """``obj`` (NumPy values and paths made JSON) as indented JSON; NaN is an error."""
    print(json.dumps(jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False))


def print_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> None:
    """A rich table on a terminal, else plain columns separated by two spaces."""
    if sys.stdout.isatty():
        try:
            from rich.console import Console
            from rich.table import Table
        except ImportError:  # pragma: no cover - rich is a dependency
            pass
        else:
            from rich.text import Text

            table = Table()
            for i, name in enumerate(header):
                table.add_column(name, no_wrap=i == 0)
            for row in rows:
                table.add_row(*(Text(c) for c in row))  # names are not markup
            Console().print(table)
            return
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())


def quiet_stdout(json_mode: bool):
    """In JSON mode, send anything printed while computing to stderr (stdout: JSON only)."""
    return redirect_stdout(sys.stderr) if json_mode else nullcontext()


def positive_int(text: str) -> int:
    """argparse type: an integer ≥ 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def add_renamed_option(p: argparse.ArgumentParser, old: str, hint: str) -> None:
    """Refuse the option ``old`` of an earlier release with ``hint`` (its new name or names):
    a usage error (``rledctl CMD: error: --seed was renamed: ...``, exit 2); not in --help."""

    class Renamed(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            parser.error(f"{option_string} was renamed: {hint}")

    dest = "renamed_" + old.lstrip("-").replace("-", "_")
    p.add_argument(old, nargs="?", action=Renamed, dest=dest, help=argparse.SUPPRESS)


def deprecated(old: str, new: str) -> None:
    """Say on stderr, in one line, that ``old`` (a spelling of an earlier release) is
    deprecated and what replaces it (``new``)."""
    print(f"rledctl: note: {old} is deprecated: {new} (docs/cli.md)", file=sys.stderr)


def add_deprecated_alias(
    p: argparse.ArgumentParser, old: str, new: str, dest: str, **kwargs
) -> None:
    """Keep the option ``old`` of an earlier release working as a hidden alias of ``new``
    (its flag, filling ``dest``): given, it says so in one line (:func:`deprecated`) and
    stores its value as ``new`` would; not in --help. ``kwargs``: ``type``, ``nargs``,
    ``const`` (``nargs=0``, ``const``: a flag that stores ``const``)."""

    class Alias(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            deprecated(option_string, f"use {new}")
            setattr(namespace, self.dest, self.const if self.nargs == 0 else values)

    p.add_argument(
        old, action=Alias, dest=dest, help=argparse.SUPPRESS, default=argparse.SUPPRESS, **kwargs
    )


def add_options(p, options: Sequence[tuple[str, dict]]) -> None:
    """Add a command's own options from a table of ``(flag, add_argument keywords)``, in
    order (``p``: a parser or an argument group)."""
    for flag, keywords in options:
        p.add_argument(flag, **keywords)


def add_switches(p, switches: Sequence[tuple[str, str]]) -> None:
    """Add a command's own on/off flags from a table of ``(flag, help)``, in order."""
    for flag, help_ in switches:
        p.add_argument(flag, action="store_true", help=help_)
