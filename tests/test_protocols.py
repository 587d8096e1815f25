"""User-supplied planners and controllers plug into the reference loop."""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.control.deadzone import DeadZone
from spacerobot.sim.engine import simulate_compiled
from spacerobot.control.protocols import Controller, Planner, Reference
from spacerobot.sim.reference import simulate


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


def test_compiled_engine_rejects_a_custom_planner():
    robot = Robot()
    with pytest.raises(ValueError, match="only the built-in RNSPlanner"):
        simulate_compiled(robot, DeadZone(), SinePlanner(), ComputedTorquePD(robot), np.zeros(6), np.zeros(6), 0.01, 10)


def test_a_python_controller_runs_in_the_compiled_loop_exactly_as_in_the_reference_loop():
    """The compiled plant calls the user's controller once per step (ZOH, theory.md §1.4): same numbers as simulate()."""
    from spacerobot.plan.rns import RNSPlanner

    robot = Robot()
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), "paper")
    tiny = DeadZone(d_plus=(1e-9,) * 3, d_minus=(-1e-9,) * 3)
    q0 = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])
    a = simulate_compiled(robot, tiny, planner, ComputedTorquePD(robot), q0, np.zeros(6), 0.01, 500)
    b = simulate(robot, tiny, planner, ComputedTorquePD(robot), q0, np.zeros(6), 0.01, 500)
    assert a.status == b.status == "ok" and a.t.size == 501
    for name in ("q", "qd", "q_md", "u", "tau", "delta_hat", "momentum", "energy"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * max(1.0, np.abs(y).max()), err_msg=name)
    assert np.abs(a.delta_hat[-1]).max() > 0  # the controller's state is recorded
    assert np.isnan(a.parts).all()  # a user law exposes no u_eq/u_sw/s/sigma


def test_an_exception_in_a_python_controller_stops_the_compiled_loop_as_a_controller_error():
    """It used to propagate (exit 1 from the CLI); now it ends the run (tests/test_user_code_errors.py)."""
    from spacerobot.plan.rns import RNSPlanner

    robot = Robot()
    planner = RNSPlanner(robot, np.array([0.03, 0.02, 0.02]), "paper")

    class Boom(ComputedTorquePD):
        def __call__(self, t, q, qd, ref, z, h):
            if t > 0.05:
                raise RuntimeError("controller failed at t > 0.05")
            return super().__call__(t, q, qd, ref, z, h)

    res = simulate_compiled(robot, DeadZone(), planner, Boom(robot), np.array([0, 0, -0.5, 0.8, 1.7, -2.65]),
                            np.zeros(6), 0.01, 100)
    assert res.status == "controller_error" and res.t.size == 6
    assert res.message == ("controller error: Boom.__call__ at t = 0.06 s raised RuntimeError: "
                           "controller failed at t > 0.05")

    class WrongShape(ComputedTorquePD):
        def __call__(self, t, q, qd, ref, z, h):
            return np.zeros(2), z

    res = simulate_compiled(robot, DeadZone(), planner, WrongShape(robot), np.array([0, 0, -0.5, 0.8, 1.7, -2.65]),
                            np.zeros(6), 0.01, 10)
    assert res.status == "controller_error" and "returned u of shape (2,); expected (3,)" in res.message
