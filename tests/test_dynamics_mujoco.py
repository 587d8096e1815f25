"""A second independent reference: MuJoCo's forward dynamics and its RK4 integrator."""
import numpy as np
import pytest

from conftest import random_states
from spacerobot import Robot
from spacerobot.sim.rk4 import integrate_fixed
from spacerobot.testing.peers import mujoco_model

mujoco = pytest.importorskip("mujoco")


def test_forward_dynamics_match_mujoco(robot, params):
    model, data = mujoco_model(params)
    for q, qd in random_states(10, seed=5):
        tau = np.array([1.0, -2.0, 0.5])
        data.qpos[:], data.qvel[:], data.ctrl[:] = q, qd, tau
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(robot.forward_dynamics(q, qd, tau), data.qacc, rtol=1e-8, atol=1e-10)
        M = np.zeros((6, 6))
        mujoco.mj_fullM(model, data, M)  # MuJoCo >= 3.3 signature
        np.testing.assert_allclose(robot.mass_matrix(q), M, rtol=1e-10, atol=1e-10)


def test_rk4_trajectory_matches_mujoco_rk4():
    robot = Robot()
    model, data = mujoco_model(robot.params, 0.01)
    q0 = np.array([0.1, 0.2, -np.pi / 6, 0.8, 1.7, -2.65])
    qd0 = np.array([0.0, 0.0, 0.01, 0.2, -0.3, 0.4])
    tau = np.array([0.5, -0.2, 0.1])
    data.qpos[:], data.qvel[:], data.ctrl[:] = q0, qd0, tau
    for _ in range(500):
        mujoco.mj_step(model, data)
    f = lambda t, x: np.r_[x[6:], robot.forward_dynamics(x[:6], x[6:], tau)]
    ours = integrate_fixed(f, np.r_[q0, qd0], 0.01, 500)[-1]
    np.testing.assert_allclose(ours, np.r_[data.qpos, data.qvel], rtol=1e-7, atol=1e-9)
