"""The compiled planar plant's RK4 stages (engine_chain.h plant_rk4_step) vs spacerobot.sim.rk4.rk4_step.

A stage's cos/sin are the step's start values rotated by the stage's angle increments d (rotate_cos_sin):
the Taylor series of cos d, sin d on four lanes while every |d| <= SMALL_ANGLE = 0.05 rad, libm for all of a
stage's angles once one |d| is beyond it (the series, 4 terms, is then off by up to d^10 / 10!: 3e-7 at
d = 1 rad).  Both regimes are run here against the Python RK4 on Robot.forward_dynamics (numpy's cos/sin of
every stage angle), with large increments of either sign alone (a stage whose large increments are all
negative must take libm as well as one whose are positive), and the LDL^T factor's structured first columns
(engine.c ldl_factor_mass) under all of them.
"""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.sim import _engine
from spacerobot.sim.rk4 import rk4_step

SMALL_ANGLE = 0.05
Q0 = np.array([0.3, -0.2, -np.pi / 6, 0.8, 1.7, -2.65])
# joint rates [rad/s]: h = 0.01 gives stage increments h c qd up to ~1 rad (large) or ~1e-3 rad (small)
RATES = {
    "small": np.array([0.01, -0.02, 0.003, 0.2, -0.3, 0.1]),
    "large-positive": np.array([0.0, 0.0, 0.0, 50.0, 30.0, 40.0]),
    "large-negative": np.array([0.0, 0.0, 0.0, -50.0, -30.0, -40.0]),
}
TAU = np.array([3.0, -2.0, 1.0])
H, STEPS = 0.01, 1


def reference(robot, x0):
    """STEPS RK4 steps in Python; also the stage angle increments h c_st k_st-1 of every step."""
    nq = robot.n_q
    f = lambda t, x: np.r_[x[nq:], robot.forward_dynamics(x[:nq], x[nq:], TAU)]  # noqa: E731
    x, incs = x0.copy(), []
    for k in range(STEPS):
        k1 = f(0.0, x)
        k2 = f(0.0, x + 0.5 * H * k1)
        k3 = f(0.0, x + 0.5 * H * k2)
        incs += [0.5 * H * k1[2:nq], 0.5 * H * k2[2:nq], H * k3[2:nq]]
        x = rk4_step(f, k * H, x, H)
    return x, np.array(incs)


@pytest.mark.parametrize("name", sorted(RATES))
def test_plant_stages_agree_with_python_rk4(name):
    robot = Robot()
    x0 = np.r_[Q0, RATES[name]]
    ref, incs = reference(robot, x0)
    fast = _engine.plant_run(3, robot.p, x0, TAU, H, STEPS)
    scale = np.abs(ref - x0).max()  # the motion over the run: the series error would show against it
    assert np.abs(fast - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()), name
    assert scale > 1e-3
    # the regime the case is meant to exercise
    if name == "small":
        assert np.abs(incs).max() < SMALL_ANGLE
    elif name == "large-positive":
        assert incs.max() > 0.3 and (incs.max(axis=1) > SMALL_ANGLE).all()
        assert (incs.min(axis=1) > -SMALL_ANGLE).all()  # only positive increments are large
    else:
        assert incs.min() < -0.3 and (incs.min(axis=1) < -SMALL_ANGLE).all()
        assert (incs.max(axis=1) < SMALL_ANGLE).all()  # only negative increments are large


def test_series_regime_would_miss_large_increments():
    """The fallback matters: cos d from the 4-term series at the largest increment above is off by far more
    than the agreement tolerance (so the agreement test above can tell the two regimes apart)."""
    d = 1.0
    series = sum((-1) ** k * d ** (2 * k) / np.prod(np.arange(1, 2 * k + 1)) for k in range(5))
    assert abs(series - np.cos(d)) > 1e-8
