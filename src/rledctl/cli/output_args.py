"""The output options of the subcommands, declared once, and the one rule of ``--out``.

``--out DIR`` is always a directory. What a command creates goes to ``--out``, by default
``out/<command>/<name>/`` (:func:`output_dir`: ``<name>`` the scenario's name; init: the
robot's, sweep: the sweep's); what a command adds to a saved result goes into that result's
directory (``animate RESULT_DIR``); a command whose result is what it prints writes nothing
unless ``--out`` is given (``bench``). ``--force`` replaces what an earlier run wrote there
(else the command refuses), ``--no-figures`` leaves the figures out, and ``--json`` prints
the result as one JSON object on stdout and nothing else
(:func:`rledctl.cli.common.quiet_stdout`). docs/cli.md states the rule; tests/test_cli_grammar.py
holds every subcommand to it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rledctl.cli.common import deprecated

__all__ = ["OUT_ROOT", "add_output_arguments", "output_dir", "output_file"]

#: Where the directories of the rule live (relative to the working directory).
OUT_ROOT = Path("out")

_OUT_HELP = {
    "creates": "output directory (default out/{command}/<{name}>)",
    "adds": "output directory (default RESULT_DIR)",
    "prints": "also write the result into DIR (default: nothing written)",
}


def add_output_arguments(
    p: argparse.ArgumentParser,
    command: str,
    out: str | None = None,
    *,
    name: str = "scenario name",
    force: bool = False,
    figures: bool = False,
) -> None:
    """A command's output options (module docstring): ``--out DIR`` when ``out`` is
    ``"creates"`` (default ``out/<command>/<name>``, ``name`` the placeholder its help shows),
    ``"adds"`` (default RESULT_DIR) or ``"prints"`` (default: nothing written); ``--force``
    with ``force``; ``--no-figures`` with ``figures``; ``--json`` always."""
    if out is not None:
        help_ = _OUT_HELP[out].format(command=command, name=name)
        p.add_argument("--out", metavar="DIR", help=help_)
    if force:
        p.add_argument(
            "--force",
            action="store_true",
            help="replace what an earlier run wrote to the output directory (default: refuse)",
        )
    if figures:
        p.add_argument("--no-figures", action="store_true", help="do not write the figures")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the result as one JSON object on stdout, nothing else",
    )


def output_dir(args: argparse.Namespace, command: str, name: str) -> Path:
    """The directory ``command`` writes to: ``--out``, else ``out/<command>/<name>``."""
    out = getattr(args, "out", None)
    return Path(out) if out else OUT_ROOT / command / name


def output_file(
    args: argparse.Namespace, command: str, default_dir: Path | None, file: str, suffixes: tuple
) -> Path | None:
    """The file ``command`` writes: ``file`` in ``--out DIR`` (``default_dir`` without it;
    None: nothing written). A ``--out`` ending in one of ``suffixes`` is the file of an
    earlier release's ``--out FILE``: still written there, with one line saying that it is
    deprecated."""
    out = getattr(args, "out", None)
    if out is None:
        return None if default_dir is None else Path(default_dir) / file
    path = Path(out)
    if path.suffix in suffixes and not path.is_dir():
        deprecated(f"{command} --out FILE", f"--out DIR writes DIR/{file}")
        return path
    return path / file
