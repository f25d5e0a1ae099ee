"""Shared fixtures: robots and their regressors are derived once per test session."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from rledctl import load_robot
from rledctl.symbolic.regressor import derive_regressor
from rledctl.symbolic.validation import relative_error  # noqa: F401 (the one definition)

DATA = Path(__file__).parent / "data"

#: Robots the identities are checked on (the issue's list + a prismatic/skewed-axis arm).
IDENTITY_ROBOTS = ["two_link", "double_pendulum", "ur5", "panda", "kinova", "z1", "skew_prismatic"]


@functools.cache
def robot_by_name(name: str):
    if name == "skew_prismatic":
        return load_robot(DATA / "skew_prismatic.urdf")
    return load_robot(name)


@functools.cache
def regressor_by_name(name: str):
    return derive_regressor(robot_by_name(name))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


# --- Dask: worker processes forked warm; one cluster per test process -------------------------

#: What the tests' Dask worker processes import before they are forked (a sweep point's
#: modules, imported at its first run otherwise: ~1.5 s of CPU per worker process).
DASK_WORKER_PRELOAD = [
    "distributed",
    "rledctl.studies.sweep",
    "rledctl.sim.run",
    "rledctl.sim.ensemble",
    "rledctl.symbolic.regressor",
]


@pytest.fixture(scope="session")
def dask_forkserver() -> dict:
    """Dask configuration for a test's own cluster: ``with dask.config.set(dask_forkserver):``
    around its start (and around its life, if a worker is to be restarted fast). Its worker
    processes are then forked from one server process of this test process that imported
    :data:`DASK_WORKER_PRELOAD` once (Dask's "forkserver" method; rledctl leaves Dask's
    default, "spawn": a fresh interpreter per worker) — the same code, started in ms."""
    import multiprocessing

    import dask
    from distributed.utils import get_mp_context

    config = {"distributed.worker.multiprocessing-method": "forkserver"}
    with dask.config.set(config):
        get_mp_context()  # Dask sets its own preload list at the first call ...
    # ... which ours replaces (before the server starts: at the first worker)
    multiprocessing.get_context("forkserver").set_forkserver_preload(DASK_WORKER_PRELOAD)
    return config


@pytest.fixture(scope="session")
def dask_cluster(dask_forkserver):
    """A scheduler and two one-thread worker processes on loopback, shared by the sweep tests
    of the session (test_sweep, test_reliability, test_ensemble) that need any scheduler, not
    a fresh one: started once, warm after the first sweep. A test that kills a worker starts
    its own cluster."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(dask_forkserver):
        cluster = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=":0",
        )
    with cluster:
        yield cluster
