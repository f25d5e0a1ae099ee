"""The built ``lib<name>.so`` of an artefact driven from Python through ctypes.

:class:`ExportedController` loads a fresh copy of the shared library, declares the C API's
signatures from the manifest and wraps init/step (with the internal reference or one
given), the parameters and the α̂/δ̂/I_d signals; a failing return code raises with the C
library's own message.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
from pathlib import Path

import numpy as np

from rledctl.errors import ConfigError, RledError
from rledctl.export.manifest import read_manifest

__all__ = ["ExportedController"]


class ExportedController:
    """The built ``lib<name>.so`` of an artefact, driven from Python (tests, the harness).

    Vectors are float64 (n,) arrays; the reference is ``(q_d, qd_dot, qd_ddot, qd_dddot)``.
    A return code other than 0 raises :class:`~rledctl.errors.RledError` with the C
    library's own message, except ``ERR_NONFINITE`` (u is returned, ``last_rc`` says so).
    """

    def __init__(self, out_dir: str | Path):
        self.out_dir = Path(out_dir)
        self.manifest = m = read_manifest(self.out_dir)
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
        # the signals' output buffers (at least one double: a NULL-free pointer), made once
        sizes = {"alpha_hat": self.n_alpha, "delta_hat": self.n_delta, "current_demand": n}
        self._sig = {k: np.zeros(max(size, 1)) for k, size in sizes.items()}
        self._sig_ptr = {k: v.ctypes.data_as(D) for k, v in self._sig.items()}
        self._sig_size = sizes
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

    def _signal(self, key: str) -> np.ndarray:
        self._check(key, self._fn[key](self._state_ptr, self._sig_ptr[key]))
        return self._sig[key][: self._sig_size[key]].copy()

    def alpha_hat(self) -> np.ndarray:
        return self._signal("alpha_hat")

    def delta_hat(self) -> np.ndarray:
        return self._signal("delta_hat")

    def current_demand(self) -> np.ndarray:
        return self._signal("current_demand")

    @property
    def sample(self) -> int:
        return int(self._sample(self._state_ptr))

    def strerror(self, code: int) -> str:
        return self._strerror(int(code)).decode()
