"""Shared fixtures: parameter sets, random states, and the Pinocchio reference model."""
import os

import numpy as np
import pytest

# every summary of the suite (subprocesses too) is taken by the C reductions and again by NumPy's: they must agree
os.environ.setdefault("SPACEROBOT_CHECK_SUMMARY", "1")

from spacerobot import Robot, RobotParams

# The paper's Table 1 (docs/theory.md §9) and a deliberately different, lighter, asymmetric set.
PARAM_SETS = {
    "table1": RobotParams(),
    "light": RobotParams(
        lengths=(0.3, 0.7, 0.5, 0.9),
        com_offsets=(0.2, 0.1, 0.6),
        masses=(80.0, 9.0, 4.0, 6.5),
        inertias=(15.0, 0.3, 0.2, 0.5),
    ),
}


@pytest.fixture(params=sorted(PARAM_SETS))
def params(request):
    return PARAM_SETS[request.param]


@pytest.fixture
def robot(params):
    return Robot(params)


def random_states(n, seed=0):
    """``n`` random (q, qd) pairs with angles over the full circle."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, 4)])
        qd = rng.uniform(-1, 1, 6)
        yield q, qd


def pinocchio_model(params):
    """The robot in Pinocchio (skips the test if Pinocchio is absent)."""
    pytest.importorskip("pinocchio")
    from spacerobot.testing.peers import pinocchio_model as build

    return build(params)
