"""``rledctl animate RESULT_DIR``: the 3D animation of a saved run → ``animation.html`` in
``--out DIR`` (default RESULT_DIR: what is added to a saved result goes beside it).

The robot is the scenario's (``--scenario``, which also gives the payloads; by default the
``scenario.yaml`` that ``rledctl simulate --out`` writes beside the result), ``--robot``, or
else the one the result names (``info.json``: a zoo or bundled name). ``rledctl simulate
--animate`` writes the same file right after the run (:func:`write_for_run`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rledctl.cli.common import positive_float, positive_int, print_json
from rledctl.cli.output_args import add_output_arguments, output_file
from rledctl.cli.robot_args import add_robot_argument
from rledctl.formats import format_value as fmt

__all__ = ["configure", "run", "write_for_run"]


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", metavar="RESULT_DIR", help="a directory written by rledctl simulate")
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML: the robot and its payloads")
    add_robot_argument(p, option=True)
    p.add_argument(
        "--fps",
        type=positive_float,
        default=30.0,
        metavar="N",
        help="frames per simulated second (default 30)",
    )
    p.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        metavar="X",
        help="initial playback speed, 1 = real time (default 1)",
    )
    p.add_argument(
        "--link-geometry",
        action="store_true",
        help="draw capsules between the joints even where the URDF's meshes resolve",
    )
    p.add_argument(
        "--max-triangles",
        type=positive_int,
        default=None,
        metavar="N",
        help="triangle budget of the meshes (default 30000)",
    )
    add_output_arguments(p, "animate", "adds")


def run(args: argparse.Namespace) -> int:
    from rledctl.sim.results import SimResult
    from rledctl.sim.scenario import load_scenario
    from rledctl.viz import animate

    result = SimResult.load(args.result)
    scenario = None
    if args.scenario:
        scenario = load_scenario(args.scenario)
    elif args.robot is None and (Path(args.result) / "scenario.yaml").is_file():
        # the scenario rledctl simulate --out wrote beside the result: the robot it ran (a
        # URDF, locked joints) and its payloads, not only the name in info.json
        scenario = load_scenario(Path(args.result) / "scenario.yaml")
    kwargs = {"fps": args.fps, "speed": args.speed, "meshes": not args.link_geometry}
    if args.max_triangles:
        kwargs["max_triangles"] = args.max_triangles
    anim = animate(result, args.robot, scenario=scenario, **kwargs)
    out = anim.save(
        output_file(args, "animate", Path(args.result), "animation.html", (".html", ".htm"))
    )
    _report(anim, out, args.json)
    return 0


def write_for_run(result, scenario, out_dir: Path) -> tuple[Path, str]:
    """``simulate --animate``: the animation of a fresh run beside its results.

    Returns the file and the line to print.
    """
    from rledctl.viz import animate

    anim = animate(result, scenario=scenario)
    path = anim.save(Path(out_dir) / "animation.html")
    return path, _summary_line(anim, path)


def _report(anim, out: Path, json_mode: bool) -> None:
    if json_mode:
        print_json(
            {
                "animation": str(out),
                "bytes": anim.size_bytes,
                "frames": anim.n_frames,
                "t_start": anim.t_start,
                "t_end": anim.t_end,
                "geometry": anim.geometry,
                "triangles": anim.n_triangles,
                "diverged": anim.diverged,
                "notes": anim.notes,
            }
        )
    else:
        print(_summary_line(anim, out))


def _summary_line(anim, out: Path) -> str:
    extra = f"; {'; '.join(anim.notes)}" if anim.notes else ""
    mark = ", up to the divergence" if anim.diverged else ""
    return (
        f"animation: {out} ({fmt(anim.size_bytes / 1e6, 2)} MB, {anim.n_frames} frames over "
        f"{fmt(anim.t_end - anim.t_start, 6)} s{mark}; {anim.geometry}{extra})"
    )
