"""``rledctl cache info|clear``: the cache (compiled libraries, export builds, xacro
expansions)."""

from __future__ import annotations

import argparse

from rledctl.cli.common import print_json
from rledctl.cli.output_args import add_output_arguments


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("info", "clear"), help="show or empty the cache")
    add_output_arguments(p, "the cache's description")


def run(args: argparse.Namespace) -> int:
    from rledctl.cache import cache_dir
    from rledctl.model.urdf import clear_check_markers
    from rledctl.model.xacro import clear_expansions, expansions
    from rledctl.symbolic.codegen import clear_cache

    root = cache_dir()
    if args.action == "clear":
        from rledctl.export.build import clear_builds

        removed = clear_cache() + clear_expansions() + clear_check_markers() + clear_builds()
        out: dict = {"cache_dir": str(root), "removed": removed}
        text = f"removed {removed} file(s) from {root}"
    else:
        libs = sorted(root.glob("*.so")) if root.is_dir() else []
        size = sum(p.stat().st_size for p in libs)
        out = {
            "cache_dir": str(root),
            "exists": root.is_dir(),
            "libraries": len(libs),
            "bytes": size,
            "xacro_expansions": len(expansions()),
        }
        text = f"{root}: {len(libs)} compiled libraries, {size / 1e6:.1f} MB"
        if out["xacro_expansions"]:
            text += f"; {out['xacro_expansions']} xacro expansion(s)"
        if not root.is_dir():
            text = f"{root}: empty (not created yet)"
    if args.json:
        print_json(out)
    else:
        print(text)
    return 0
