"""Building an artefact with its Makefile, and measuring what its README reports.

:func:`build_artefact` runs ``make`` (one warning without make or a C compiler);
:func:`measure_timing` times one step against one ``pin.aba`` call; :func:`measure_stack`
bounds the stack of one step from gcc's ``-fstack-usage``.
"""

from __future__ import annotations

import os
import re
import shutil
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from rledctl.errors import RledError
from rledctl.interrupt import run_process

__all__ = ["build_artefact", "measure_stack", "measure_timing"]


def _tools() -> tuple[str | None, str | None]:
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    return shutil.which("make"), (cc if cc and shutil.which(cc) else None)


def build_artefact(out_dir: str | Path, name: str, targets: tuple[str, ...] = ("all", "shared")):
    """Run the artefact's Makefile; True when built, False (one warning) without make or cc.

    Raises:
        RledError: the build failed (the compiler's first error line).
    """
    make, cc = _tools()
    if make is None or cc is None:
        warnings.warn(
            "rledctl: export: no make or C compiler on PATH: sources written, not built",
            RuntimeWarning,
            stacklevel=2,
        )
        return False
    env = {**os.environ, "CC": cc}
    proc = run_process([make, "-s", "-C", str(out_dir), *targets], env=env)
    if proc.returncode != 0:
        lines = [ln for ln in (proc.stderr + proc.stdout).splitlines() if "error" in ln.lower()]
        first = (lines or (proc.stderr.strip().splitlines() or ["?"]))[0]
        raise RledError(f"export: building {name} failed: {first.strip()}")
    return True


def measure_timing(
    out_dir: Path, name: str, setup=None, samples: int = 20000, repeats: int = 7
) -> dict:
    """CPU time of one step (``make timing``'s program) and, interleaved with it, of one
    ``pin.aba`` call of the plant's model from Python (the ratio is the verdict)."""
    make, _ = _tools()
    run_process([make, "-s", "-C", str(out_dir), f"{name}_timing"], check=True)
    exe = Path(out_dir) / f"{name}_timing"
    c_ns, aba_us = [], []
    aba = _aba_timer(setup) if setup is not None else None
    for _ in range(3):
        out = run_process([str(exe), str(samples), str(repeats)], check=True).stdout
        c_ns.append(float(out.split("ns_per_step=")[1].split()[0]))
        if aba is not None:
            aba_us.append(aba())
    res = {
        "ns_per_step": statistics.median(c_ns),
        "samples": samples,
        "repeats": repeats,
        "clock": "CLOCK_THREAD_CPUTIME_ID",
        "machine": _cpu(),
    }
    if aba_us:
        res["pin_aba_us"] = statistics.median(aba_us)
        res["ratio_to_pin_aba"] = res["ns_per_step"] / 1e3 / res["pin_aba_us"]
    return res


_NOT_ON_STEP = re.compile(
    r"(gain|_init|_ref\b|_step_ref|_params|_param_vector|_alpha_hat|_delta_hat|_current_demand|"
    r"_sample\b|_strerror|_checkout|_release|_incref|_decref|_n_in|_n_out|_default_in|_name_"
    r"|_sparsity_|_work|_casadi_|_reset_|_pack_ref_)"
)


def measure_stack(out_dir: Path, name: str) -> dict | None:
    """An upper bound on the stack one ``<name>_step`` uses: the sum of the frames (gcc
    ``-fstack-usage``, the Makefile's flags) of every function it can reach — its own, the
    API's helpers and all of CasADi's law and reference functions (no recursion, so the
    deepest chain is at most their sum). None without gcc or when a frame is dynamic."""
    _, cc = _tools()
    if cc is None:
        return None
    frames: dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="rledctl-stack-") as tmp:
        for src in (f"{name}_law.c", f"{name}_controller.c"):
            obj = Path(tmp) / (Path(src).stem + ".o")
            proc = run_process(
                [
                    cc,
                    "-std=c99",
                    "-O2",
                    "-ffp-contract=off",
                    "-fPIC",
                    "-fstack-usage",
                    "-c",
                    str(Path(out_dir) / src),
                    "-o",
                    str(obj),
                ]
            )
            su = obj.with_suffix(".su")
            if proc.returncode != 0 or not su.is_file():
                return None
            for line in su.read_text().splitlines():
                where, size, kind = line.rsplit("\t", 2)
                if kind.strip() not in ("static", "bounded"):
                    return None
                frames[where.rsplit(":", 1)[-1]] = int(size)
    step = f"{name}_step" if f"{name}_step" in frames else f"{name}_step_ref"

    def reachable(f: str) -> bool:
        key = f[len(name) :] if f.startswith(name) else "_" + f
        return f == step or not _NOT_ON_STEP.search(key)

    on_path = {f: b for f, b in frames.items() if reachable(f)}
    return {
        "function": step,
        "bound_bytes": int(sum(on_path.values())),
        "largest_frame_bytes": int(max(on_path.values(), default=0)),
        "frames": on_path,
        "tool": "gcc -fstack-usage -O2",
    }


def _cpu() -> str:
    import platform

    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _aba_timer(setup, N: int = 2000):
    """A function timing one ``pin.aba`` call of the plant (CPU µs, from a Python loop)."""
    import pinocchio as pin

    model = setup.plant.model
    data = model.createData()
    robot = setup.plant.robot
    rng = np.random.default_rng(0)
    q = robot.to_pin_q(robot.random_configuration(rng, N))
    v, tau = rng.normal(size=(N, robot.n)), rng.normal(size=(N, robot.n))

    def run() -> float:
        aba = pin.aba
        t0 = time.thread_time()
        for k in range(N):
            aba(model, data, q[k], v[k], tau[k])
        return 1e6 * (time.thread_time() - t0) / N

    run()
    return run
