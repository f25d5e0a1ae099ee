"""The logged record of one closed-loop run, its metrics, and save/load.

A :class:`SimResult` holds the samples logged every ``info["log_every"]`` controller
steps: times, positions, desired positions, currents, voltages and the adaptive estimates
α̂ (eq. (9)) and δ̂ (eq. (20)). :attr:`SimResult.metrics` summarises it in a JSON-able
dict; :meth:`SimResult.save` writes ``results.npz``, ``metrics.json``, ``info.json``,
``signals.csv`` (and figures) and last ``manifest.json`` (every file's size and SHA-256, a run
id) into a temporary sibling directory renamed into place when complete — one write; an
interrupt during the CSV or the figures keeps the data — and :func:`add_files` adds files to
a saved result the same way (a partial run's ``signals.csv``); :meth:`SimResult.load`
reads the data back after checking the manifest (an interrupted or mixed directory is
refused with one line). A signal never leaves a half-written directory: the renames run
under :func:`rledctl.interrupt.deferred` and an interrupted step removes its temporary
directory. The directory's mechanics (atomic replacement, the manifest, JSON-able values)
come first in this module.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rledctl.errors import ConfigError, DivergenceError
from rledctl.formats import jsonable
from rledctl.interrupt import deferred, phase

__all__ = [
    "MANIFEST",
    "MANIFEST_FORMAT",
    "PI_SLACK",
    "SimResult",
    "add_files",
    "check_writable_result_dir",
    "replace_dir",
]


#: The file :meth:`SimResult.save` writes last: every file of the result, its size and hash.
MANIFEST = "manifest.json"


MANIFEST_FORMAT = "rledctl-result-1"


#: Extensions of files a result directory holds; one the manifest does not list is a mix.
_RESULT_SUFFIXES = (".npz", ".json", ".csv", ".png")


def check_writable_result_dir(directory: str | Path, force: bool = False) -> Path:
    """Check, before a run, that a result can be saved to ``directory``; return it.

    The directory must not exist, or be empty, or (with ``force``) be a saved result (it
    is replaced by the next :meth:`SimResult.save`); its nearest existing ancestor must be
    a writable directory. Raises :class:`ConfigError` with one line saying which and what to do.
    """
    out = Path(directory)
    empty_dir = out.is_dir() and not out.is_symlink() and not any(out.iterdir())
    if (out.exists() or out.is_symlink()) and not empty_dir:
        if not force:
            what = "a saved result" if (out / MANIFEST).is_file() else "it exists"
            raise ConfigError(
                f"{out}: {what}; not overwritten (pass --force to replace it, or choose "
                "another --out)"
            )
        _check_replaceable(out)
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{out}: cannot write the result: {parent} is not a directory")
    try:  # a real probe: permissions, read-only file systems, /proc, ... (os.access is not)
        os.rmdir(tempfile.mkdtemp(prefix=".rledctl-probe-", dir=parent))
    except OSError as exc:
        raise ConfigError(
            f"{out}: cannot write the result: {parent}: {exc.strerror or exc}"
        ) from None
    return out


def _check_replaceable(out: Path) -> None:
    """``out`` may be replaced by a save: absent, empty, or a result directory."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ConfigError(f"{out}: exists and is not a directory; a result is not written over it")
    if out.is_dir() and any(out.iterdir()) and not (out / MANIFEST).is_file():
        if not (out / "results.npz").is_file():  # a result from before manifests is replaced
            raise ConfigError(
                f"{out}: a non-empty directory that is not a saved result; not replaced "
                "(choose another output directory)"
            )


def replace_dir(tmp: Path, out: Path, run_id: str) -> None:
    """Rename the complete directory ``tmp`` to ``out`` atomically: an old ``out`` is moved
    aside (``.<name>.old-<run_id>-<id>``) and deleted only once ``tmp`` is in place, or put
    back if the rename fails — ``out`` is always the old result or the new one, never half
    (signals are held meanwhile: :func:`rledctl.interrupt.deferred`)."""
    with deferred():
        old = None
        if out.exists():
            old = out.parent / f".{out.name}.old-{run_id}-{uuid.uuid4().hex[:8]}"
            os.rename(out, old)
        try:
            os.rename(tmp, out)
        except BaseException:
            if old is not None:  # put the old result back
                os.rename(old, out)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _write_atomically(
    out: Path, run_id: str, fill: Callable[[Path], object], known: dict | None = None
) -> None:
    """Write a result directory: ``fill(tmp)`` writes the files into a temporary sibling
    ``.<name>.partial-<id>``, the manifest (run ``run_id``; the digests of files in ``known``
    reused) is written last, and ``tmp`` replaces ``out``. On any exception or interrupt the
    temporary directory is removed (signals held meanwhile) and ``out`` is as before."""
    tmp = out.parent / f".{out.name}.partial-{uuid.uuid4().hex[:16]}"
    try:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp.mkdir()
        except OSError as exc:
            raise ConfigError(f"{out}: cannot write the result: {exc.strerror or exc}") from None
        fill(tmp)
        files = sorted(p.name for p in tmp.iterdir() if p.is_file() and p.name != MANIFEST)
        known = known or {}
        manifest = {
            "format": MANIFEST_FORMAT,
            "run_id": run_id,
            "files": {name: known.get(name) or _digest(tmp / name) for name in files},
        }
        _write_json(tmp / MANIFEST, manifest)
        replace_dir(tmp, out, run_id)
    except BaseException:
        with deferred():
            shutil.rmtree(tmp, ignore_errors=True)
        raise


def add_files(directory: str | Path, write: Callable[[Path], object]) -> Path:
    """Add files to a saved result, atomically: the result's files are hard-linked (copied
    where links are not possible) into a temporary sibling, ``write(tmp)`` adds its files
    there, a new manifest (same run id) lists them all and the copy replaces ``directory``.
    Interrupted or failing, the result stays as it was. Returns ``directory``.

    Raises :class:`ConfigError` when ``directory`` is not a saved result."""
    src = Path(directory)
    path = src / MANIFEST
    try:
        manifest = json.loads(path.read_text())
        known, run_id = dict(manifest["files"]), str(manifest["run_id"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        raise ConfigError(f"{src}: not a saved result (no readable {MANIFEST})") from None

    def fill(tmp: Path) -> None:
        for name in known:
            try:
                os.link(src / name, tmp / name)
            except OSError:
                shutil.copy2(src / name, tmp / name)
        write(tmp)

    _write_atomically(src, run_id, fill, known)
    return src


def _check_manifest(src: Path) -> str:
    """Check ``src`` against its manifest (complete, one run); return the run id."""
    path = src / MANIFEST
    if not path.is_file():
        raise ConfigError(
            f"{src}: no {MANIFEST}: an incomplete save (interrupted) or not written by "
            "SimResult.save; rerun the simulation"
        )
    try:
        manifest = json.loads(path.read_text())
        files, run_id = manifest["files"], str(manifest["run_id"])
        assert isinstance(files, dict)
    except (json.JSONDecodeError, KeyError, TypeError, AssertionError):
        raise ConfigError(f"{path}: not a result manifest") from None
    for name, expected in files.items():
        f = src / name
        if not f.is_file():
            raise ConfigError(f"{src}: incomplete result: {name} (listed in {MANIFEST}) is missing")
        if not isinstance(expected, dict) or _digest(f) != {
            "size": expected.get("size"),
            "sha256": expected.get("sha256"),
        }:
            raise ConfigError(
                f"{src}: {name} is not the file of this run (size or SHA-256 differs from "
                f"{MANIFEST}): a mixed or modified directory"
            )
    stray = sorted(
        p.name
        for p in src.iterdir()
        if p.is_file()
        and p.suffix in _RESULT_SUFFIXES
        and p.name not in files
        and p.name != MANIFEST
    )
    if stray:
        raise ConfigError(
            f"{src}: {stray[0]} is not part of the saved run (not in {MANIFEST}): a mixed directory"
        )
    return run_id


def _digest(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return {"size": path.stat().st_size, "sha256": h.hexdigest()}


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(jsonable(obj), indent=2) + "\n")


#: Slack [same unit as α̂] allowed when checking θ_min ≤ α̂ ≤ θ_max (round-off of Proj).
PI_SLACK = 1e-12


_ARRAYS = ("t", "q", "q_des", "I", "I_des", "u", "alpha_hat", "delta_hat")


_BOUNDS = ("theta_min", "theta_max")


#: Prefix of the law's signals in ``results.npz``.
_LAW_SIGNAL = "law_signal."


@dataclass(eq=False)
class SimResult:
    """Samples of one run (N logged samples, n joints, p adapted parameters).

    ``t``: (N,) s. ``q``, ``q_des``: (N, n) rad. ``I``, ``I_des``: (N, n) A, armature
    current and its desired value I_d (eq. (6)). ``u``: (N, n) V, applied voltage.
    ``alpha_hat``: (N, p), the estimate α̂ of eq. (9) (p may be 0). ``delta_hat``: (N, 3),
    the robust gains δ̂ of eq. (20), or (N, 0) for controllers without δ̂.
    ``theta_min``/``theta_max``: (p,) bounds of the projection box Π (empty if unknown).
    ``joint_names``: n names. ``info``: JSON-able (robot, controller, backend, Ts,
    log_every, status "ok"/"diverged", divergence {"t", "cause"} or None, wall_time_s, the
    peaks over every sample ``peak_abs_I``, ``peak_abs_u``, ``time_over_current_limit``,
    ``time_over_effort_limit`` (:func:`rledctl.sim.run_record.run_info`), ...).
    ``law_signals``: the law's other signals by name (what its ``update`` returns besides
    ``I_d``, ``alpha_hat``, ``delta_hat``), each (N, size) at the logged samples.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    q_des: NDArray[np.float64]
    I: NDArray[np.float64]
    I_des: NDArray[np.float64]
    u: NDArray[np.float64]
    alpha_hat: NDArray[np.float64] | None = None
    delta_hat: NDArray[np.float64] | None = None
    theta_min: NDArray[np.float64] | None = None
    theta_max: NDArray[np.float64] | None = None
    joint_names: tuple[str, ...] = ()
    info: dict[str, Any] = field(default_factory=dict)
    law_signals: dict[str, NDArray[np.float64]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).ravel()
        N = self.t.size
        for name in ("q", "q_des", "I", "I_des", "u"):
            setattr(self, name, _as_2d(getattr(self, name), N, name))
        n = self.q.shape[1]
        for name in ("q_des", "I", "I_des", "u"):
            if getattr(self, name).shape != (N, n):
                raise ValueError(f"SimResult.{name}: shape {getattr(self, name).shape} != {(N, n)}")
        for name in ("alpha_hat", "delta_hat"):
            value = getattr(self, name)
            setattr(self, name, np.zeros((N, 0)) if value is None else _as_2d(value, N, name))
        for name in _BOUNDS:
            value = getattr(self, name)
            setattr(self, name, np.zeros(0) if value is None else np.asarray(value, float).ravel())
            size = getattr(self, name).size
            if size not in (0, self.p):
                raise ValueError(f"SimResult.{name}: {size} values, p = {self.p}")
        if not self.joint_names:
            self.joint_names = tuple(f"q{i + 1}" for i in range(n))
        self.joint_names = tuple(str(s) for s in self.joint_names)
        if len(self.joint_names) != n:
            raise ValueError(f"SimResult.joint_names: {len(self.joint_names)} names, n = {n}")
        self.info = dict(self.info)
        self.law_signals = {
            str(k): _as_2d(v, N, f"law_signals[{k!r}]") for k, v in (self.law_signals or {}).items()
        }

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q.shape[1]

    @property
    def p(self) -> int:
        """Number of adapted parameters (columns of α̂)."""
        return self.alpha_hat.shape[1]

    def raise_if_diverged(self) -> SimResult:
        """This result, or :class:`~rledctl.errors.DivergenceError` (with ``t`` [s] and
        ``cause``) if the run diverged — for scripts that treat a divergence as a failure
        (``simulate(...)`` itself returns the partial result and says so in ``info``)."""
        if self.info.get("status") == "diverged":
            d = self.info.get("divergence") or {}
            t, cause = d.get("t"), d.get("cause", "divergence")
            where = "" if t is None else f" at t = {t:.6g} s"
            raise DivergenceError(f"run diverged{where}: {cause}", t=t, cause=cause)
        return self

    def peak_abs(self, name: str) -> NDArray[np.float64]:
        """max |I| [A] (``name="I"``) or max |u| [V] (``"u"``) per joint (n,) over every
        controller sample when the loop counted it (``info["peak_abs_I"]``, ``["peak_abs_u"]``:
        not only the logged samples), joined with the logged rows (a diverged run's last row,
        x_{k+1}, is not a sample); NaN if a logged value is NaN or nothing was logged."""
        logged = getattr(self, name)
        peak = np.max(np.abs(logged), axis=0) if logged.shape[0] else np.full(self.n, math.nan)
        every = self.info.get(f"peak_abs_{name}")
        if every is None or len(every) != self.n:
            return peak
        return np.maximum(peak, np.array([math.nan if v is None else v for v in every], float))

    @property
    def q_tilde(self) -> NDArray[np.float64]:
        """Tracking error q̃ = q − q_d: (N, n) rad."""
        return self.q - self.q_des

    @cached_property
    def metrics(self) -> dict[str, Any]:
        """JSON-able summary (per-joint lists in joint order; non-finite values → None).

        ``rms_q_tilde`` / ``max_abs_q_tilde`` [rad] over the whole run, ``*_last_quarter``
        over t ≥ t0 + 0.75 (t_end − t0), ``*_first_second`` over t ≤ t0 + 1 s;
        ``max_abs_u`` [V] per joint and ``max_abs_u_overall``; ``max_abs_I`` [A] per joint
        and overall, over every controller sample (:meth:`peak_abs`; the logged samples of a
        result saved before the loop counted them); ``total_variation_u`` [V]
        Σ_k |u_{k+1} − u_k| per joint, a chattering measure over every controller sample
        (``info["u_total_variation"]``, counted by the loop) or, when the loop did not count
        it, over the logged samples; ``alpha_in_Pi``
        (θ_min − 1e-12 ≤ α̂ ≤ θ_max + 1e-12 at every sample; None if p = 0 or Π unknown);
        ``delta_hat_nondecreasing`` (None without δ̂); ``status``, ``t_end`` [s],
        ``wall_time_s``, ``n_samples``.
        """
        N = self.t.size
        e = self.q_tilde
        t0 = float(self.t[0]) if N else 0.0
        t_end = float(self.t[-1]) if N else 0.0
        last = self.t >= t0 + 0.75 * (t_end - t0)
        first = self.t <= t0 + 1.0
        out: dict[str, Any] = {"joint_names": list(self.joint_names)}
        for suffix, mask in (("", slice(None)), ("_last_quarter", last), ("_first_second", first)):
            out[f"rms_q_tilde{suffix}"] = _rms(e[mask])
            out[f"max_abs_q_tilde{suffix}"] = _maxabs(e[mask])
        for name in ("u", "I"):
            peak = self.peak_abs(name)
            out[f"max_abs_{name}"] = peak.tolist()
            out[f"max_abs_{name}_overall"] = float(np.max(peak))
        # Σ|u_{k+1} − u_k| at every controller sample when the loop counted it, else on the log
        tv = self.info.get("u_total_variation")
        if tv is None or len(tv) != self.n:
            tv = np.sum(np.abs(np.diff(self.u, axis=0)), axis=0).tolist()
        out["total_variation_u"] = tv
        out["alpha_in_Pi"] = self._alpha_in_pi()
        out["delta_hat_nondecreasing"] = (
            None
            if self.delta_hat.shape[1] == 0
            else bool(np.all(np.diff(self.delta_hat, axis=0) >= -PI_SLACK))
        )
        out["status"] = self.info.get("status", "ok")
        out["t_end"] = t_end
        out["wall_time_s"] = self.info.get("wall_time_s")
        out["n_samples"] = int(N)
        return jsonable(out)

    def save(
        self,
        directory: str | Path,
        also: Callable[[Path], Iterable[Path | str] | None] | None = None,
        csv: bool = True,
        extras: Callable[[Path], Iterable[Path | str] | None] | None = None,
    ) -> Path:
        """Write the result into ``directory`` in one atomic step.

        ``results.npz``, ``metrics.json``, ``info.json``, the files ``also(tmp_dir)`` writes
        (small ones: the scenario), with ``csv`` (default) ``signals.csv``
        (:meth:`write_signals_csv`), the files ``extras(tmp_dir)`` writes (figures) and
        ``manifest.json`` (written last: every file's size and SHA-256 and a run id, also in
        ``info.json``; :meth:`load` checks them), in a temporary sibling
        (``.<name>.partial-<id>``) renamed to ``directory`` when complete.

        An interrupt (Ctrl-C, SIGTERM) while ``signals.csv`` or the extras are written stops
        them at once: what they wrote is dropped, the data is renamed into place (loadable)
        and the interrupt is raised again with ``saved_data = True`` on it. An interrupt or
        failure before leaves the old result or nothing: never a mix, and no temporary
        directory. (To save the data first and add files later: :func:`add_files`.)

        Returns the directory. Raises :class:`ConfigError` when ``directory`` exists and
        is not a saved result (a non-empty directory without a manifest, or a file), or
        cannot be written.
        """
        out = Path(directory)
        _check_replaceable(out)
        run_id = uuid.uuid4().hex[:16]
        stopped: list[BaseException] = []

        def fill(tmp: Path) -> None:
            self._write_data(tmp, run_id)
            if also is not None:
                also(tmp)
            if not (csv or extras is not None):
                return
            data = {p.name for p in tmp.iterdir()}
            try:
                if csv:
                    self.write_signals_csv(tmp / "signals.csv")
                if extras is not None:
                    extras(tmp)
            except KeyboardInterrupt as exc:  # the data stays: the rest is dropped
                with deferred():
                    for p in tmp.iterdir():
                        if p.name not in data:
                            shutil.rmtree(p) if p.is_dir() else p.unlink()
                stopped.append(exc)

        _write_atomically(out, run_id, fill)
        if stopped:
            stopped[0].saved_data = True  # type: ignore[attr-defined]
            raise stopped[0]
        return out

    def _write_data(self, out: Path, run_id: str) -> None:
        arrays = {name: getattr(self, name) for name in (*_ARRAYS, *_BOUNDS)}
        arrays.update((_LAW_SIGNAL + k, v) for k, v in self.law_signals.items())
        np.savez(out / "results.npz", joint_names=np.array(self.joint_names, dtype=str), **arrays)
        phase("save")  # an observer (tests/test_interrupt.py): a signal in the middle of a save
        _write_json(out / "metrics.json", self.metrics)
        _write_json(out / "info.json", {**jsonable(self.info), "run_id": run_id})

    def write_signals_csv(self, path: str | Path) -> Path:
        """The logged signals as CSV (one row per logged sample, 17 significant digits):
        header ``t,q_<name>...,q_des_<name>...,I_<name>...,I_des_<name>...,u_<name>...``, then
        the law's other signals, ``law_<signal>_<joint name>`` for a signal of n values, else
        ``law_<signal>_<i>`` (i from 0)."""
        blocks = ("q", "q_des", "I", "I_des", "u")
        header = ["t"] + [f"{b}_{name}" for b in blocks for name in self.joint_names]
        for key, value in self.law_signals.items():
            names = self.joint_names if value.shape[1] == self.n else range(value.shape[1])
            header += [f"law_{key}_{name}" for name in names]
        columns = [getattr(self, b) for b in blocks] + list(self.law_signals.values())
        table = np.column_stack([self.t, *columns])
        np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")
        return Path(path)

    @classmethod
    def load(cls, directory: str | Path) -> SimResult:
        """Read a result written by :meth:`save` (results.npz and info.json).

        The directory must be complete and of one run: ``manifest.json`` present, every
        file it lists present with its size and SHA-256, ``info.json`` of the same run id,
        and no result file the manifest does not list. Raises :class:`ConfigError` (one
        line naming the directory) otherwise.
        """
        src = Path(directory)
        npz, info_path = src / "results.npz", src / "info.json"
        for f in (npz, info_path):
            if not f.is_file():
                raise ConfigError(f"not a saved SimResult: {f} not found")
        run_id = _check_manifest(src)
        try:
            with np.load(npz, allow_pickle=False) as data:
                arrays = {name: data[name] for name in (*_ARRAYS, *_BOUNDS)}
                names = tuple(str(s) for s in data["joint_names"])
                law = {
                    k[len(_LAW_SIGNAL) :]: data[k] for k in data.files if k.startswith(_LAW_SIGNAL)
                }
        except (OSError, ValueError, KeyError) as exc:
            raise ConfigError(f"{npz}: not a readable SimResult array file ({exc})") from None
        try:
            info = json.loads(info_path.read_text())
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{info_path}: invalid JSON ({exc.msg}, line {exc.lineno})") from None
        if not isinstance(info, dict) or info.pop("run_id", None) != run_id:
            raise ConfigError(
                f"{src}: info.json is not from the run of manifest.json (a mixed directory)"
            )
        return cls(**arrays, joint_names=names, info=info, law_signals=law)

    def _alpha_in_pi(self) -> bool | None:
        if self.p == 0 or self.theta_min.size == 0 or self.theta_max.size == 0:
            return None
        a = self.alpha_hat
        return bool(
            np.all(a >= self.theta_min - PI_SLACK) and np.all(a <= self.theta_max + PI_SLACK)
        )


def _as_2d(value: Any, N: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and arr.size == N:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != N:
        raise ValueError(f"SimResult.{name}: expected ({N}, ·), got shape {arr.shape}")
    return arr


def _rms(x: NDArray) -> list[float]:
    if x.shape[0] == 0:
        return [math.nan] * x.shape[1]
    return np.sqrt(np.mean(x * x, axis=0)).tolist()


def _maxabs(x: NDArray) -> list[float]:
    if x.shape[0] == 0:
        return [math.nan] * x.shape[1]
    return np.max(np.abs(x), axis=0).tolist()
