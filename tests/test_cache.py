"""The disk cache's bound: least recently used entries out after a write, the cap respected,
every kind counted by ``rledctl cache info`` and removed by ``cache clear``."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import casadi as ca
import pytest

from rledctl import cache
from rledctl.cli.main import main

KB = 1000


@pytest.fixture
def root(tmp_path, monkeypatch) -> Path:
    monkeypatch.setenv("RLEDCTL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv(cache.CACHE_MAX_MB_ENV, "0.010")  # 10 kB
    (tmp_path / "cache").mkdir()
    return tmp_path / "cache"


def _file(path: Path, size: int, age: float) -> Path:
    """A file of ``size`` bytes last used ``age`` seconds ago (its entry too)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"\0" * size)
    when = time.time() - age
    os.utime(path, (when, when))
    if path.parent.name not in ("cache", "urdf-checked"):  # an entry directory
        os.utime(path.parent, (when, when))
    return path


def _names(root: Path) -> set[str]:
    return {str(e.path.relative_to(root)) for e in cache.entries()}


def test_a_write_evicts_the_least_recently_used_entries_until_the_cap_holds(root):
    """15 kB in four entries of three kinds, then a 3 kB library written under a 10 kB cap:
    the two oldest entries go (4 kB + 4 kB: 18 → 10 kB), the newer two and the new one stay."""
    _file(root / "a_old.so", 4 * KB, age=400)
    _file(root / "export" / "k1" / "lib.a", 2 * KB, age=300)
    _file(root / "export" / "k1" / "lib.so", 2 * KB, age=300)
    _file(root / "xacro" / "d1" / "arm.urdf", 3 * KB, age=200)
    _file(root / "b.so", 4 * KB, age=100)
    new = _file(root / "c_new.so", 3 * KB, age=0)
    removed = cache.stored(new)
    assert [p.name for p in removed] == ["a_old.so", "k1"]
    assert _names(root) == {"xacro/d1", "b.so", "c_new.so"}
    assert sum(e.bytes for e in cache.entries()) == 10 * KB <= cache.max_bytes()


def test_using_an_entry_keeps_it_longer(root):
    """The xacro expansion is the oldest, but used (touched) it outlives an untouched library;
    marking a file inside an entry directory marks the entry."""
    urdf = _file(root / "xacro" / "d1" / "arm.urdf", 4 * KB, age=500)
    _file(root / "b.so", 4 * KB, age=100)
    cache.used(urdf)
    assert [e.path.name for e in cache.entries()] == ["b.so", "d1"]  # oldest first
    removed = cache.stored(_file(root / "c_new.so", 4 * KB, age=0))
    assert [p.name for p in removed] == ["b.so"]
    assert _names(root) == {"xacro/d1", "c_new.so"}


def test_the_entry_just_written_a_build_under_way_and_foreign_files_stay(root):
    """An entry larger than the cap is kept (it was just written); a young temporary build
    directory, an empty marker and a file rledctl did not write are never removed; an old
    leftover is."""
    _file(root / "tmpbuilding" / "x.c", 5 * KB, age=10)  # a concurrent build
    _file(root / "tmpleftover" / "x.c", 5 * KB, age=7200)  # a killed build, 2 h ago
    _file(root / "notes.txt", 50 * KB, age=9000)  # someone else's
    _file(root / "urdf-checked" / "abc", 0, age=8000)  # an empty marker: frees nothing
    big = _file(root / "huge.so", 20 * KB, age=0)
    removed = cache.stored(big)
    assert [p.name for p in removed] == ["tmpleftover"]
    assert (root / "notes.txt").is_file() and big.is_file() and (root / "tmpbuilding").is_dir()
    assert (root / "urdf-checked" / "abc").is_file()


def test_no_cap_when_the_variable_is_zero_and_a_bad_value_warns(root, monkeypatch):
    _file(root / "a.so", 40 * KB, age=100)
    monkeypatch.setenv(cache.CACHE_MAX_MB_ENV, "0")
    assert cache.max_bytes() is None and cache.stored(_file(root / "b.so", 1, 0)) == []
    monkeypatch.setenv(cache.CACHE_MAX_MB_ENV, "lots")
    with pytest.warns(RuntimeWarning, match="RLEDCTL_CACHE_MAX_MB"):
        assert cache.max_bytes() == cache.DEFAULT_MAX_MB * 1e6


def test_cache_info_counts_every_kind_and_clear_removes_all_of_them(root, capsys):
    _file(root / "rledctl_phi_a_0123.so", 2048, age=50)
    _file(root / "export" / "k1" / "lib.a", 100, age=40)
    _file(root / "export" / "k1" / "lib.so", 200, age=40)
    _file(root / "xacro" / "d1" / "arm.urdf", 300, age=30)
    _file(root / "urdf-checked" / "abc", 0, age=20)
    _file(root / "analysis" / "k2.json", 50, age=15)
    _file(root / "tmpold" / "x.c", 400, age=7200)
    _file(root / "keep.txt", 7, age=10)
    assert main(["cache", "info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    kinds = {k: (v["entries"], v["files"], v["bytes"]) for k, v in info["kinds"].items()}
    assert kinds == {
        "compiled": (1, 1, 2048),
        "export": (1, 2, 300),
        "xacro": (1, 1, 300),
        "urdf_checked": (1, 1, 0),
        "analysis": (1, 1, 50),
        "other": (1, 1, 400),
    }
    assert info["bytes"] == 3098 and info["files"] == 7 and info["max_bytes"] == 10 * KB
    assert (info["foreign"]["files"], info["foreign"]["bytes"]) == (1, 7)
    assert main(["cache", "info"]) == 0
    text = capsys.readouterr().out
    assert "7 file(s), 0 MB (cap 0.01 MB)" in text and "export: 1 entry, 2 file(s)" in text
    assert main(["cache", "clear"]) == 0
    assert "removed 7 file(s)" in capsys.readouterr().out
    assert [p.name for p in root.iterdir()] == ["keep.txt"]


def test_a_compiled_library_is_stored_through_the_bound(root, monkeypatch):
    """codegen writes through :func:`rledctl.cache.stored`: an old library beyond a tiny cap
    is evicted when a new one is compiled, and a reused library is marked used."""
    from rledctl.symbolic.codegen import compile_function

    old = _file(root / "stale_0000.so", 10 * KB, age=1000)
    x = ca.SX.sym("x")
    f = compile_function(ca.Function("rledctl_test_cache_sq", [x], [x * x]))
    assert float(f(3.0)) == 9.0
    libs = [p for p in root.glob("rledctl_test_cache_sq_*.so")]
    assert len(libs) == 1 and not old.exists()
    when = time.time() - 600
    os.utime(libs[0], (when, when))
    compile_function(ca.Function("rledctl_test_cache_sq", [x], [x * x]))  # reused
    assert time.time() - libs[0].stat().st_mtime < 60


# ----------------------------------------------------------------------------- in a process

#: Every in-process table rledctl keeps (docs/architecture.md "Caches"): name → bound
#: (None: one entry per key object alive).
TABLES = {
    "cache.code_digest": 1,
    "control.model_functions.nominal": None,
    "control.model_functions.regressor": None,
    "control.registry.plugins": 64,
    "export.build.compiler_versions": 16,
    "sim.compiled.sinusoid_filler": 1,
    "sim.ensemble.function_hashes": 256,
    "sim.ensemble.runners": 8,
    "sim.integrator.joint_groups": 256,
    "sim.plots.fonts": 16,
    "sim.plots.labels": 1024,
    "sim.scenario.file_hashes": 4096,
    "sim.scenario_build.regressors": None,
    "sim.scenario_build.robots": 16,
    "studies.excite.vjp": None,
    "studies.stability.traces": 8,
}

#: Module-level mutable containers that are state, not caches (named, with why).
STATE = {
    ("cache.py", "_TABLES"),  # the registry of the tables themselves
    ("interrupt.py", "_alarm"),  # SIGALRM's previous handler while re-delivery is armed
    ("interrupt.py", "_children"),  # process groups of running children (killed on a signal)
    ("interrupt.py", "_phase_observers"),  # the one seam a caller watches phases through
    ("symbolic/codegen.py", "_warned"),  # a warning said once per process
}


def test_every_memo_table_is_registered_bounded_and_cleared_by_the_one_path():
    import rledctl.control.model_functions  # noqa: F401  (every module that keeps a table)
    import rledctl.control.registry  # noqa: F401
    import rledctl.export.build  # noqa: F401
    import rledctl.sim.ensemble  # noqa: F401
    import rledctl.sim.plots  # noqa: F401
    import rledctl.sim.scenario_build  # noqa: F401
    import rledctl.studies.excite  # noqa: F401
    import rledctl.studies.stability  # noqa: F401
    import rledctl.studies.sweep  # noqa: F401
    from rledctl.sim.scenario import load_scenario

    assert {k: b for k, (_, b) in cache.memo_tables().items()} == TABLES
    load_scenario(Path(__file__).parents[1] / "configs" / "two_link_paper.yaml").build()
    filled = {k for k, (n, _) in cache.memo_tables().items() if n}
    assert {"sim.scenario_build.robots", "sim.scenario_build.regressors"} <= filled
    assert cache.clear(cache.MEMORY) == 0  # the process's tables only: nothing on disk
    assert all(n == 0 for n, _ in cache.memo_tables().values()), cache.memo_tables()


def test_an_lru_table_drops_the_least_recently_used_beyond_its_bound():
    table = cache.LRUCache(3)
    for k in "abc":
        table.put(k, k.upper())
    assert table.get("a") == "A"  # a is now the most recent: b goes first
    table.put("d", "D")
    assert "b" not in table and {"a", "c", "d"} <= {k for k in "abcd" if k in table}
    assert table.get_or_compute("e", lambda: "E") == "E" and len(table) == 3
    with pytest.raises(ValueError):
        cache.LRUCache(0)


def test_no_module_keeps_an_unregistered_cache():
    """A module-level dict, set, list or weak dictionary in src/ is a cache outside the one
    idiom (unbounded, not cleared by cache.clear) unless it is named process state."""
    import ast

    src = Path(cache.__file__).parent
    empty = {"dict", "set", "list", "OrderedDict", "WeakKeyDictionary", "WeakValueDictionary"}
    found = set()
    for path in src.rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            target, value = None, None
            if isinstance(node, ast.Assign) and len(node.targets) == 1:
                target, value = node.targets[0], node.value
            elif isinstance(node, ast.AnnAssign) and node.value is not None:
                target, value = node.target, node.value
            if not isinstance(target, ast.Name):
                continue
            is_empty = (
                isinstance(value, (ast.Dict, ast.Set, ast.List))
                and not (getattr(value, "keys", None) or getattr(value, "elts", None))
            ) or (
                isinstance(value, ast.Call)
                and not value.args
                and (getattr(value.func, "id", None) or getattr(value.func, "attr", None)) in empty
            )
            if is_empty:
                found.add((str(path.relative_to(src)), target.id))
    assert found == STATE, found ^ STATE


def test_a_stored_analysis_is_read_back_and_written_through_the_bound(root, monkeypatch):
    """cache.analysis: computed once per key, read back exactly (JSON floats round-trip), a
    kind of its own for ``cache info``; its first write in a process applies the bound (an
    old entry beyond the cap evicted), later ones per ANALYSIS_SCAN_BYTES written."""
    old = _file(root / "stale_0000.so", 10 * KB, age=1000)
    monkeypatch.setattr(cache, "_unscanned", [None])  # a process that wrote none yet
    calls = []

    def compute():
        calls.append(1)
        return {"x": [0.1, 1e-300, -0.0, float("inf")], "s": "a"}

    first = cache.analysis("ab" * 32, "test", compute)
    assert not old.exists()  # the first write applied the bound
    again = cache.analysis("ab" * 32, "test", compute)
    assert again == first and len(calls) == 1 and again["x"][:2] == [0.1, 1e-300]
    assert cache.usage()["analysis"]["entries"] == 1
    later = _file(root / "stale_0001.so", 10 * KB, age=1000)
    cache.analysis("cd" * 32, "test", compute)  # within ANALYSIS_SCAN_BYTES: no scan
    assert later.exists() and len(calls) == 2
