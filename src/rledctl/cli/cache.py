"""``rledctl cache info|clear``: the cache (compiled libraries, export builds, xacro
expansions, URDF check markers, anything else in it) by kind, its size and cap; or empty it."""

from __future__ import annotations

import argparse

from rledctl.cli.common import print_json
from rledctl.cli.output_args import add_output_arguments
from rledctl.formats import format_value


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "action",
        choices=("info", "clear"),
        help="show what the cache holds (by kind, with its size cap: $RLEDCTL_CACHE_MAX_MB) "
        "or empty it",
    )
    add_output_arguments(p, "cache")


def run(args: argparse.Namespace) -> int:
    from rledctl.cache import FOREIGN, KINDS, cache_dir, clear, max_bytes, usage

    root = cache_dir()
    if args.action == "clear":
        removed = clear()
        out: dict = {"cache_dir": str(root), "removed": removed}
        text = f"removed {removed} file(s) from {root}"
    else:
        kinds = usage()
        cap = max_bytes()
        total, foreign = kinds.pop("total"), kinds.pop(FOREIGN)
        out = {
            "cache_dir": str(root),
            "exists": root.is_dir(),
            "bytes": total["bytes"],
            "files": total["files"],
            "max_bytes": cap,
            "kinds": kinds,
            "foreign": foreign,
        }
        cap_text = "no cap" if cap is None else f"cap {format_value(cap / 1e6, 6)} MB"
        text = f"{root}: {total['files']} file(s), {_mb(total['bytes'])} MB ({cap_text})"
        for kind in KINDS:
            k = kinds[kind]
            if k["entries"]:
                text += (
                    f"\n  {kind}: {k['entries']} entr{'y' if k['entries'] == 1 else 'ies'}, "
                    f"{k['files']} file(s), {_mb(k['bytes'])} MB"
                )
        if foreign["entries"]:
            text += (
                f"\n  and {foreign['files']} file(s), {_mb(foreign['bytes'])} MB not "
                "written by rledctl (never removed)"
            )
        if not root.is_dir():
            text = f"{root}: empty (not created yet; {cap_text})"
    if args.json:
        print_json(out)
    else:
        print(text)
    return 0


def _mb(n_bytes: int) -> str:
    """A size in MB to 0.1 MB, by the one number formatter (2000 MB, not 2e+03)."""
    return format_value(round(n_bytes / 1e6, 1), 6)
