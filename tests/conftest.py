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
