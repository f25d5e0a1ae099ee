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


# --- Dask: one warm cluster per test process --------------------------------------------------


@pytest.fixture(scope="session")
def dask_cluster():
    """A scheduler and two one-thread worker processes on loopback, shared by the sweep tests
    of the session (test_sweep, test_reliability, test_ensemble) that need any scheduler, not
    a fresh one: started once, its workers warm (imports, robots) after the first sweep. A
    test that kills a worker starts its own cluster."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        yield cluster
