"""User-supplied planners and controllers plug into the reference loop (issue #3 item 4)."""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.deadzone import DeadZone
from spacerobot.engine import simulate_compiled
from spacerobot.protocols import Controller, Planner, Reference
from spacerobot.sim import simulate


class SinePlanner:
    """q_md = q_m0 + a sin(w t); its state is the start point (constant)."""

    def initial_state(self, q_m0):
        return np.array(q_m0, float)

    def derivative(self, t, z):
        return np.zeros(3)

    def reference(self, t, z):
        a, w = 0.05, 0.5
        return Reference(z + a * np.sin(w * t), a * w * np.cos(w * t) * np.ones(3), -a * w * w * np.sin(w * t) * np.ones(3))


class ComputedTorquePD:
    """tau = D* (qdd_d + Kd ed + Kp e) + h*, with an integral of |e| as its state."""

    def __init__(self, robot):
        self.robot = robot

    def initial_state(self):
        return np.zeros(3)

    def __call__(self, t, q, qd, ref, z, h):
        D_star, h_star = self.robot.reduced_dynamics(q, qd)
        e, ed = ref.q_md - q[3:], ref.qd_md - qd[3:]
        u = D_star @ (ref.qdd_md + 8.0 * ed + 16.0 * e) + h_star
        return u, z + h * np.abs(e)


def test_custom_planner_and_controller_track_without_dead_zone():
    robot = Robot()
    planner, ctrl = SinePlanner(), ComputedTorquePD(robot)
    assert isinstance(planner, Planner) and isinstance(ctrl, Controller)
    tiny = DeadZone(d_plus=(1e-9,) * 3, d_minus=(-1e-9,) * 3)
    q0 = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])
    res = simulate(robot, tiny, planner, ctrl, q0, np.zeros(6), 0.01, 1000)
    e = res.q[:, 3:] - res.q_md
    assert res.status == "ok"
    assert np.abs(e[res.t > 3]).max() < 1e-3  # PD with poles at -4 converges
    assert np.abs(res.delta_hat[-1]).max() > 0  # the controller state is recorded
    np.testing.assert_allclose(res.momentum, 0, atol=1e-9)


def test_compiled_engine_rejects_custom_objects():
    robot = Robot()
    with pytest.raises(ValueError, match="only the built-in RNSPlanner and NFTSMController"):
        simulate_compiled(robot, DeadZone(), SinePlanner(), ComputedTorquePD(robot), np.zeros(6), np.zeros(6), 0.01, 10)
