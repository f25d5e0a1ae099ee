"""Benchmark ``--animate``: the animation page of a 20 s run of a 7-dof arm (panda).

Usage (from the repository root):

    .venv/bin/python benchmarks/bench_animation.py                 # panda, 20 s
    .venv/bin/python benchmarks/bench_animation.py --robots panda ur5 z1 --browser

Goals (issue 15): ``animate`` + save under 5 s and the file under 20 MB for panda over 20 s
(601 frames at 30 fps). The run itself is simulated once (compiled backend) and not timed
into the goal. With ``--browser`` the page is also opened in headless Chromium (software
WebGL, SwiftShader) to time its start and count the frames it renders per second while
playing: a floor, since any GPU renders these few ten thousand triangles far faster.
Writes benchmarks/results/animation.json. This is not a test: nothing fails.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "animation.json"
GOAL_S, GOAL_MB = 5.0, 20.0


def bench_robot(name: str, duration: float, repeats: int, out_dir: Path) -> dict:
    from rledctl import load_scenario, simulate
    from rledctl.viz import animate

    scenario = load_scenario(ROOT / "configs" / f"{name}.yaml").with_updates(
        simulation={"duration": duration}
    )
    t = time.perf_counter()
    result = simulate(scenario, progress=False)
    sim_s = time.perf_counter() - t
    walls, anim = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        anim = animate(result, scenario=scenario)
        path = anim.save(out_dir / name)
        walls.append(time.perf_counter() - t)
    size_mb = path.stat().st_size / 1e6
    wall = statistics.median(walls)
    return {
        "robot": name,
        "dof": result.n,
        "duration_s": duration,
        "simulate_s": round(sim_s, 3),
        "animate_s": round(wall, 3),
        "animate_s_all": [round(w, 3) for w in walls],
        "steps_s": {k: round(v, 3) for k, v in anim.timings.items()},
        "bytes": path.stat().st_size,
        "frames": anim.n_frames,
        "triangles": anim.n_triangles,
        "geometry": anim.geometry,
        "goal_met": wall < GOAL_S and size_mb < GOAL_MB,
        "page": str(path),
    }


def bench_browser(rows: list[dict]) -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--no-first-run",
        "--disable-background-networking",
        "--window-size=1100,720",
        f"--user-data-dir={tempfile.mkdtemp(prefix='rledctl-bench-')}",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(options=options, service=Service("/usr/bin/chromedriver"))
    try:
        for row in rows:
            t = time.perf_counter()
            driver.get(Path(row["page"]).as_uri() + "?paused")
            while not driver.execute_script("return !!window.rledAnim"):
                time.sleep(0.02)
            row["browser_start_s"] = round(time.perf_counter() - t, 3)
            s0 = driver.execute_script("window.rledAnim.play(); return window.rledAnim.state()")
            time.sleep(3.0)
            s1 = driver.execute_script(
                "var s = window.rledAnim.state(); window.rledAnim.pause(); return s"
            )
            row["swiftshader_renders_per_s"] = round((s1["renders"] - s0["renders"]) / 3.0, 1)
    finally:
        driver.quit()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["panda"])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--browser", action="store_true", help="also time the page in Chromium")
    parser.add_argument("--out", type=Path, default=RESULTS, help=f"default {RESULTS}")
    args = parser.parse_args(argv)
    out_dir = Path(tempfile.mkdtemp(prefix="rledctl-anim-bench-"))
    rows = []
    for name in args.robots:
        print(f"{name}: simulating {args.duration:g} s, animating ...", file=sys.stderr)
        rows.append(bench_robot(name, args.duration, args.repeats, out_dir))
    if args.browser:
        bench_browser(rows)
    print(f"{'robot':8} {'dof':>3} {'frames':>6} {'tri':>6} {'animate s':>9} {'MB':>6}  goal")
    for r in rows:
        print(
            f"{r['robot']:8} {r['dof']:>3} {r['frames']:>6} {r['triangles']:>6} "
            f"{r['animate_s']:>9.2f} {r['bytes'] / 1e6:>6.2f}  "
            f"{'met' if r['goal_met'] else 'MISSED'} (< {GOAL_S:g} s, < {GOAL_MB:g} MB)  "
            + " ".join(f"{k}={v}" for k, v in r["steps_s"].items())
            + (
                f"  browser start {r['browser_start_s']} s, "
                f"{r['swiftshader_renders_per_s']} renders/s (SwiftShader)"
                if "browser_start_s" in r
                else ""
            )
        )
    from rledctl.bench.core import write_record

    write_record(args.out, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
