"""RK4 order and the invariants of the torque-free plant (docs/theory.md §1.4, eq. (41))."""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.sim.rk4 import RK4_A, RK4_C, RK4_W, integrate_fixed


def test_tableau_rows_sum_to_nodes():
    assert [sum(a) for a in RK4_A] == list(RK4_C)
    assert sum(RK4_W) == pytest.approx(1.0)


def test_rk4_global_error_falls_16x_per_halving():
    # x' = A x, exact solution by matrix exponential; a rotation with decay
    A = np.array([[-0.1, 2.0], [-2.0, -0.1]])
    from scipy.linalg import expm

    x0 = np.array([1.0, 0.0])
    T = 3.0
    exact = expm(A * T) @ x0
    errs = []
    for n in (30, 60, 120, 240):
        xs = integrate_fixed(lambda t, x: A @ x, x0, T / n, n)
        errs.append(np.linalg.norm(xs[-1] - exact))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 14) & (ratios < 18)), ratios


def test_rk4_order_on_the_robot():
    robot = Robot()
    q0 = np.array([0.1, -0.2, -np.pi / 6, 0.8, 1.7, -2.65])
    x0 = np.r_[q0, 0.0, 0.0, 0.0, 0.3, -0.4, 0.5]
    tau = np.array([2.0, -3.0, 1.0])
    f = lambda t, x: np.r_[x[6:], robot.forward_dynamics(x[:6], x[6:], tau * np.cos(t))]
    T = 2.0
    ref = integrate_fixed(f, x0, T / 800, 800)[-1]
    errs = [np.abs(integrate_fixed(f, x0, T / n, n)[-1] - ref).max() for n in (25, 50, 100)]
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 12) & (ratios < 20)), ratios


def test_torque_free_run_conserves_momentum_and_energy():
    """20 s, h = 0.01, zero torque, the robot tumbling: p_x, p_y, L and T stay put."""
    robot = Robot()
    q0 = np.array([0.3, -0.1, -np.pi / 6, 0.8, 1.7, -2.65])
    qd0 = np.array([0.02, -0.01, 0.05, 0.4, -0.6, 0.9])
    f = lambda t, x: np.r_[x[6:], robot.forward_dynamics(x[:6], x[6:], np.zeros(3))]
    drifts = []
    for h in (0.01, 0.005):
        xs = integrate_fixed(f, np.r_[q0, qd0], h, round(20 / h))
        mom = np.array([robot.momentum(x[:6], x[6:]) for x in xs[::50]])
        T = np.array([robot.kinetic_energy(x[:6], x[6:]) for x in xs[::50]])
        assert np.abs(xs[-1, 3:6] - xs[0, 3:6]).max() > 1.0  # the arm really moved
        drifts.append([np.abs(mom - mom[0]).max() / np.abs(mom[0]).max(), np.abs(T - T[0]).max() / T[0]])
    drifts = np.array(drifts)
    assert np.all(drifts[0] <= 1e-7), drifts
    # the residual drift is RK4 truncation error: it shrinks ~2^4 with h
    assert np.all(drifts[0] / drifts[1] > 8), drifts


def test_energy_balance_under_torque():
    """dT/dt = tau^T qd_m (theory.md eq. (41)): integrate joint work alongside."""
    robot = Robot()
    q0 = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])
    tau = lambda t: np.array([0.5 * np.sin(t), -0.3, 0.2 * np.cos(2 * t)])

    def f(t, x):
        qdd = robot.forward_dynamics(x[:6], x[6:12], tau(t))
        return np.r_[x[6:12], qdd, tau(t) @ x[9:12]]

    xs = integrate_fixed(f, np.r_[q0, np.zeros(6), 0.0], 0.01, 1000)
    T = robot.kinetic_energy(xs[-1, :6], xs[-1, 6:12])
    assert T > 1e-3
    assert T == pytest.approx(xs[-1, 12], rel=1e-8)
    np.testing.assert_allclose(robot.momentum(xs[-1, :6], xs[-1, 6:12]), 0, atol=1e-7)  # RK4 truncation only
