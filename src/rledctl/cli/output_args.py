"""The output options of the subcommands, declared once: ``--out``, ``--force``,
``--no-figures`` and ``--json`` (JSON mode: one JSON object on stdout and nothing else,
:func:`rledctl.cli.common.quiet_stdout`)."""

from __future__ import annotations

import argparse

__all__ = ["add_output_arguments"]


def add_output_arguments(
    p: argparse.ArgumentParser,
    json: str,
    out: str | None = None,
    *,
    force: str | None = None,
    figures: bool = False,
    **out_options,
) -> None:
    """A command's output options, declared once: ``--out`` (``out``: its help; ``out_options``:
    ``metavar`` (default DIR), ``required``, ``default``, ``type``), ``--force`` (``force``:
    its help; without it a command refuses to replace what is there), ``--no-figures``
    (``figures``), and ``--json`` (``json``: what it prints; stdout then holds that one JSON
    object and nothing else: :func:`~rledctl.cli.common.quiet_stdout`)."""
    if out is not None:
        p.add_argument("--out", help=out, **{"metavar": "DIR", **out_options})
    if force is not None:
        p.add_argument("--force", action="store_true", help=force)
    if figures:
        p.add_argument("--no-figures", action="store_true", help="do not write the figures")
    p.add_argument("--json", action="store_true", help=f"print {json} as JSON only")
