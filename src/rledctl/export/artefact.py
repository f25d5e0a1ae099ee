"""``export_controller``: a scenario's law as a directory of dependency-free C, built with its
own Makefile, and :class:`ExportedController`, the built shared library driven from Python.

The artefact directory holds ``<name>_controller.c``/``.h`` (the API),
``<name>_law.c``/``.h`` (CasADi's generated law, reference and gains map), ``main.c``,
``timing.c``, ``Makefile``, ``README.md`` and ``<name>_controller.json`` (the layout the
harness checks). Building it (``make all shared``) compiles the objects once, with
``-fPIC``, into both ``lib<name>.a`` and ``lib<name>.so``: the library the harness loads
holds the very objects a drive links.
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import re
import shutil
import statistics
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rledctl.errors import ConfigError, RledError
from rledctl.export import csource
from rledctl.export.readme import readme
from rledctl.export.trace import TracedLaw, c_identifier, check_name, trace_law

__all__ = [
    "Artefact",
    "ExportedController",
    "build_artefact",
    "export_controller",
    "resolve_setup",
]

MANIFEST_VERSION = 1


def resolve_setup(target: Any):
    """(setup, scenario name) from a Setup, a Scenario or a scenario YAML path."""
    from rledctl.sim.scenario import Scenario, load_scenario
    from rledctl.sim.system import Setup

    if isinstance(target, Setup):
        return target, getattr(target.controller, "name", "controller")
    if isinstance(target, (str, Path)):
        target = load_scenario(target)
    if isinstance(target, Scenario):
        return target.build(), target.name
    raise ConfigError(
        f"export: expected a scenario (file or object) or a Setup, got {type(target).__name__}"
    )


@dataclass
class Artefact:
    """An exported controller directory.

    Attributes:
        out_dir: the directory; name: the C prefix; manifest: the parsed JSON layout.
        built: whether ``make all shared`` ran; timing: ``make timing``'s numbers (or None).
    """

    out_dir: Path
    name: str
    manifest: dict
    built: bool = False
    timing: dict | None = None
    files: list[Path] = field(default_factory=list)

    @property
    def shared_library(self) -> Path:
        return self.out_dir / f"lib{self.name}.so"

    @property
    def static_library(self) -> Path:
        return self.out_dir / f"lib{self.name}.a"

    @property
    def example(self) -> Path:
        return self.out_dir / f"{self.name}_example"

    def load(self) -> ExportedController:
        """The built shared library as an :class:`ExportedController`."""
        return ExportedController(self.out_dir)

    @classmethod
    def open(cls, out_dir: str | Path) -> Artefact:
        """An artefact directory written by :func:`export_controller` (its manifest read)."""
        out_dir = Path(out_dir)
        manifest = _read_manifest(out_dir)
        built = (out_dir / f"lib{manifest['name']}.so").is_file()
        return cls(out_dir, manifest["name"], manifest, built, manifest.get("timing"))


def _read_manifest(out_dir: Path) -> dict:
    found = sorted(out_dir.glob("*_controller.json")) if out_dir.is_dir() else []
    if not found:
        raise ConfigError(f"{out_dir}: no exported controller here (no *_controller.json)")
    if len(found) > 1:
        raise ConfigError(f"{out_dir}: more than one exported controller manifest")
    try:
        manifest = json.loads(found[0].read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{found[0]}: unreadable manifest ({exc})") from None
    if manifest.get("format") != "rledctl-export" or "name" not in manifest:
        raise ConfigError(f"{found[0]}: not an rledctl export manifest")
    return manifest


def export_controller(
    target: Any,
    out_dir: str | Path,
    name: str | None = None,
    *,
    build: bool = True,
    timing: bool = True,
    overwrite: bool = False,
) -> Artefact:
    """Export the law of a scenario as dependency-free C (module docstring).

    Args:
        target: a :class:`~rledctl.sim.scenario.Scenario`, its YAML path, or a
            :class:`~rledctl.sim.system.Setup`.
        out_dir: the artefact directory (created; refused if it holds anything but a
            previous export, which ``overwrite`` replaces).
        name: the C prefix (default: the scenario's name made a C identifier).
        build: run ``make all shared`` (needs make and a C compiler; without them the
            sources are written and one warning says so).
        timing: also run ``make timing`` and measure one ``pin.aba`` call for the README.
        overwrite: replace a previous export in ``out_dir``.

    Raises:
        ConfigError: the controller has no compiled form (a plain Python controller), the
            name is not a C identifier, or the directory is not free (one line each).
    """
    setup, scenario_name = resolve_setup(target)
    name = check_name(name or c_identifier(scenario_name))
    tl = trace_law(setup.controller, setup.trajectory, name)
    out_dir = Path(out_dir)
    _prepare(out_dir, overwrite)
    desc = _description(setup, scenario_name, tl)
    magic = int(hashlib.sha256(_layout_key(tl).encode()).hexdigest()[:7], 16) + 1
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        files, layout = _write_sources(tl, desc, magic, out_dir)
    except BaseException:
        if created:  # nothing half-written left behind (the next export would refuse it)
            shutil.rmtree(out_dir, ignore_errors=True)
        raise
    manifest = _manifest(tl, desc, layout)
    art = Artefact(out_dir, name, manifest, files=files)
    _write_manifest(art)  # first: a failed build can be replaced by the next export
    if build:
        art.built = build_artefact(out_dir, name)
        if art.built:
            manifest["stack"] = measure_stack(out_dir, name)
        if art.built and timing:
            art.timing = measure_timing(out_dir, name, setup)
            manifest["timing"] = art.timing
    _write_manifest(art)
    (out_dir / "README.md").write_text(readme(tl, desc, layout, art.timing, manifest.get("stack")))
    art.files += [out_dir / "README.md", out_dir / f"{name}_controller.json"]
    return art


def _write_sources(tl: TracedLaw, desc, magic: int, out_dir: Path):
    """CasADi's ``<name>_law.c``/``.h``, the API, example, timing program and Makefile."""
    name = tl.name
    c_law, h_law, work = csource.casadi_source(tl, out_dir)
    files = [c_law, h_law]
    # the law's and the reference's work vectors live in the state (the gains map's on the stack)
    state_work = max([w["SZ_W"] for fn, w in work.items() if fn != f"{name}_gain_map"] + [0])
    layout = csource.Layout.of(tl, magic, state_work)
    texts = {
        f"{name}_controller.h": csource.controller_h(tl, desc, layout),
        f"{name}_controller.c": csource.controller_c(tl, desc, layout),
        "main.c": csource.example_c(tl, desc),
        "timing.c": csource.timing_c(tl, desc),
        "Makefile": csource.makefile(tl),
    }
    for fname, text in texts.items():
        path = out_dir / fname
        path.write_text(text)
        files.append(path)
    return files, layout


def _prepare(out_dir: Path, overwrite: bool) -> None:
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise ConfigError(f"export: {out_dir} exists and is not a directory")
    if not any(out_dir.iterdir()):
        return
    try:
        _read_manifest(out_dir)
    except ConfigError:
        raise ConfigError(
            f"export: {out_dir} is not empty and holds no previous export: choose another --out"
        ) from None
    if not overwrite:
        raise ConfigError(f"export: {out_dir} holds a previous export (--force to replace it)")
    shutil.rmtree(out_dir)


def _description(setup, scenario_name: str, tl: TracedLaw) -> csource.Description:
    from rledctl import __version__

    law = setup.controller
    robot = setup.plant.robot
    alpha_names: tuple[str, ...] = ()
    reg = getattr(law, "regressor", None)
    if reg is not None and len(getattr(reg, "parameter_names", ())) == tl.n_alpha:
        alpha_names = tuple(str(a) for a in reg.parameter_names)
    return csource.Description(
        scenario=str(scenario_name),
        law=str(law.name),
        robot=str(robot.name),
        joint_names=tuple(str(j) for j in robot.joint_names),
        joint_types=tuple(str(t) for t in robot.joint_types),
        Ts=float(law.Ts),
        alpha_names=alpha_names,
        trajectory=type(setup.trajectory).__name__,
        version=__version__,
    )


def _layout_key(tl: TracedLaw) -> str:
    parts = [tl.name, str(tl.n), ",".join(tl.inputs)]
    parts += [f"{f.name}:{f.size}" for f in tl.state] + ["|"]
    parts += [f"{f.name}:{f.size}" for f in tl.params]
    parts += [str(tl.n_alpha), str(tl.n_delta), str(tl.ref_fn is not None)]
    return ";".join(parts)


def _manifest(tl: TracedLaw, desc: csource.Description, layout: csource.Layout) -> dict:
    import casadi as ca

    return {
        "format": "rledctl-export",
        "format_version": MANIFEST_VERSION,
        "name": tl.name,
        "law": desc.law,
        "scenario": desc.scenario,
        "robot": desc.robot,
        "rledctl": desc.version,
        "casadi": ca.__version__,
        "n": tl.n,
        "Ts": desc.Ts,
        "inputs": list(csource.inputs_in_c_order(tl)),
        "law_inputs": list(tl.inputs),
        "joint_names": list(desc.joint_names),
        "joint_types": list(desc.joint_types),
        "state": [f.as_dict() for f in tl.state],
        "params": [f.as_dict() for f in tl.params],
        "gains": None if tl.gains is None else [f.as_dict() for f in tl.gains.fields],
        "gains_note": tl.gains_note,
        "n_alpha": tl.n_alpha,
        "n_delta": tl.n_delta,
        "n_params": tl.np_,
        "n_law_state": tl.nx,
        "state_doubles": layout.doubles,
        "layout": {
            "x": layout.x,
            "x_before": layout.xb,
            "p": layout.p,
            "u": layout.u,
            "I_d": layout.I_d,
            "alpha_hat": layout.alpha,
            "delta_hat": layout.delta,
            "work": layout.w,
            "magic": layout.magic,
        },
        "has_reference": tl.ref_fn is not None,
        "reference_note": tl.ref_note,
        "alpha_names": list(desc.alpha_names),
        "instructions": {fn.name(): int(fn.n_instructions()) for fn in tl.functions()},
    }


def _write_manifest(art: Artefact) -> None:
    path = art.out_dir / f"{art.name}_controller.json"
    path.write_text(json.dumps(art.manifest, indent=2, ensure_ascii=False) + "\n")


# --------------------------------------------------------------------------- build, timing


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
    proc = subprocess.run(
        [make, "-s", "-C", str(out_dir), *targets], capture_output=True, text=True, env=env
    )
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
    subprocess.run(
        [make, "-s", "-C", str(out_dir), f"{name}_timing"], check=True, capture_output=True
    )
    exe = Path(out_dir) / f"{name}_timing"
    c_ns, aba_us = [], []
    aba = _aba_timer(setup) if setup is not None else None
    for _ in range(3):
        out = subprocess.run(
            [str(exe), str(samples), str(repeats)], capture_output=True, text=True, check=True
        ).stdout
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
            proc = subprocess.run(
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
                ],
                capture_output=True,
                text=True,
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


# --------------------------------------------------------------------------- ctypes


class ExportedController:
    """The built ``lib<name>.so`` of an artefact, driven from Python (tests, the harness).

    Vectors are float64 (n,) arrays; the reference is ``(q_d, qd_dot, qd_ddot, qd_dddot)``.
    A return code other than 0 raises :class:`~rledctl.errors.RledError` with the C
    library's own message, except ``ERR_NONFINITE`` (u is returned, ``last_rc`` says so).
    """

    def __init__(self, out_dir: str | Path):
        self.out_dir = Path(out_dir)
        self.manifest = m = _read_manifest(self.out_dir)
        self.name = P = m["name"]
        lib = self.out_dir / f"lib{P}.so"
        if not lib.is_file():
            raise ConfigError(f"{self.out_dir}: lib{P}.so not built (make shared)")
        # a fresh copy per load: dlopen caches by path, and a rebuilt library must be seen
        self._tmp = tempfile.TemporaryDirectory(prefix="rledctl-export-")
        copy = Path(self._tmp.name) / lib.name
        shutil.copy2(lib, copy)
        self.lib = ctypes.CDLL(str(copy))
        self.n = n = int(m["n"])
        self.inputs = tuple(m["inputs"])
        self.has_reference = bool(m["has_reference"])
        self.n_params, self.n_alpha, self.n_delta = m["n_params"], m["n_alpha"], m["n_delta"]
        self.state_doubles = int(m["state_doubles"])
        self.state = (ctypes.c_double * self.state_doubles)()
        self.state_size = ctypes.sizeof(self.state)
        D = ctypes.POINTER(ctypes.c_double)
        V, S = ctypes.c_void_p, ctypes.c_size_t
        meas = [D] * len(self.inputs)
        self._fn = {}
        sig = {
            "init_ref": [V, S, V, *meas, D, D, D, D, D],
            "step_ref": [V, *meas, D, D, D, D, D],
            "get_param_vector": [V, D, S],
            "set_param_vector": [V, D, S],
            "alpha_hat": [V, D],
            "delta_hat": [V, D],
            "current_demand": [V, D],
        }
        if self.has_reference:
            sig["init"] = [V, S, V, *meas, D]
            sig["step"] = [V, ctypes.c_longlong, *meas, D]
        for key, argtypes in sig.items():
            f = getattr(self.lib, f"{P}_{key}")
            f.argtypes, f.restype = argtypes, ctypes.c_int
            self._fn[key] = f
        self._sample = getattr(self.lib, f"{P}_sample")
        self._sample.argtypes, self._sample.restype = [V], ctypes.c_longlong
        self._strerror = getattr(self.lib, f"{P}_strerror")
        self._strerror.argtypes, self._strerror.restype = [ctypes.c_int], ctypes.c_char_p
        self.u = np.zeros(n)
        self._buf = {k: np.zeros(n) for k in (*self.inputs, "q_d", "qd_dot", "qd_ddot", "qd_dddot")}
        self._ptr = {k: v.ctypes.data_as(D) for k, v in self._buf.items()}
        self._u_ptr = self.u.ctypes.data_as(D)
        self._state_ptr = ctypes.cast(self.state, V)
        self.last_rc = 0

    # -- calls

    def _check(self, what: str, rc: int) -> None:
        self.last_rc = rc
        if rc != 0 and rc != -5:
            msg = self._strerror(rc).decode()
            raise RledError(f"{self.name}_{what}: {msg} (code {rc})")

    def _load(self, meas: dict[str, np.ndarray], ref=None) -> list:
        for k in self.inputs:
            if meas.get(k) is None:
                raise ConfigError(f"{self.name}: the law measures {k}: give it")
            self._buf[k][:] = meas[k]
        ptrs = [self._ptr[k] for k in self.inputs]
        if ref is not None:
            for k, v in zip(("q_d", "qd_dot", "qd_ddot", "qd_dddot"), ref, strict=True):
                self._buf[k][:] = v
            ptrs += [self._ptr[k] for k in ("q_d", "qd_dot", "qd_ddot", "qd_dddot")]
        return ptrs

    def _check_params(self, vec: np.ndarray) -> None:
        if vec.size != self.n_params:
            raise ConfigError(
                f"{self.name}: {vec.size} parameter values given, the export has "
                f"{self.n_params} ({self.name.upper()}_N_PARAMS)"
            )

    def _params_ptr(self, params):
        """The parameters as the ``const <name>_params *`` argument (None: the defaults).

        ``<name>_params`` is a struct of doubles in the manifest's order, so a flat vector
        of ``n_params`` doubles is its memory image."""
        if params is None:
            return None, None
        vec = np.ascontiguousarray(params, dtype=float).ravel()
        self._check_params(vec)
        return vec, (vec.ctypes.data if vec.size else None)

    def init(self, q0, I0, q_dot0=None, params=None) -> np.ndarray:
        """Sample 0 at t = 0 with the internal reference; u_0 [V]."""
        if not self.has_reference:
            note = self.manifest["reference_note"]
            raise ConfigError(f"{self.name}: no internal reference: {note}")
        keep, p = self._params_ptr(params)
        ptrs = self._load({"q": q0, "I": I0, "q_dot": q_dot0})
        rc = self._fn["init"](self._state_ptr, self.state_size, p, *ptrs, self._u_ptr)
        self._check("init", rc)
        del keep
        return self.u.copy()

    def init_ref(self, q0, I0, ref, q_dot0=None, params=None) -> np.ndarray:
        """Sample 0 with the reference given; u_0 [V]."""
        keep, p = self._params_ptr(params)
        ptrs = self._load({"q": q0, "I": I0, "q_dot": q_dot0}, ref)
        rc = self._fn["init_ref"](self._state_ptr, self.state_size, p, *ptrs, self._u_ptr)
        self._check("init_ref", rc)
        del keep
        return self.u.copy()

    def step(self, k: int, q, I, q_dot=None) -> np.ndarray:
        """Sample k (the internal reference at t = k·Ts); u_k [V]."""
        ptrs = self._load({"q": q, "I": I, "q_dot": q_dot})
        self._check("step", self._fn["step"](self._state_ptr, int(k), *ptrs, self._u_ptr))
        return self.u.copy()

    def step_ref(self, q, I, ref, q_dot=None) -> np.ndarray:
        """The next sample with the reference given; u [V]."""
        ptrs = self._load({"q": q, "I": I, "q_dot": q_dot}, ref)
        self._check("step_ref", self._fn["step_ref"](self._state_ptr, *ptrs, self._u_ptr))
        return self.u.copy()

    def call(self, what: str, *args) -> int:
        """The raw C function ``<name>_<what>`` with ctypes arguments; its return code."""
        return int(self._fn[what](*args))

    # -- parameters and signals

    def get_params(self) -> np.ndarray:
        out = np.zeros(self.n_params)
        D = ctypes.POINTER(ctypes.c_double)
        self._check(
            "get_param_vector",
            self._fn["get_param_vector"](self._state_ptr, out.ctypes.data_as(D), out.size),
        )
        return out

    def set_params(self, values) -> None:
        vec = np.ascontiguousarray(values, dtype=float).ravel()
        self._check_params(vec)
        D = ctypes.POINTER(ctypes.c_double)
        self._check(
            "set_param_vector",
            self._fn["set_param_vector"](self._state_ptr, vec.ctypes.data_as(D), vec.size),
        )

    def _signal(self, key: str, size: int) -> np.ndarray:
        out = np.zeros(max(size, 1))
        D = ctypes.POINTER(ctypes.c_double)
        self._check(key, self._fn[key](self._state_ptr, out.ctypes.data_as(D)))
        return out[:size]

    def alpha_hat(self) -> np.ndarray:
        return self._signal("alpha_hat", self.n_alpha)

    def delta_hat(self) -> np.ndarray:
        return self._signal("delta_hat", self.n_delta)

    def current_demand(self) -> np.ndarray:
        return self._signal("current_demand", self.n)

    @property
    def sample(self) -> int:
        return int(self._sample(self._state_ptr))

    def strerror(self, code: int) -> str:
        return self._strerror(int(code)).decode()
