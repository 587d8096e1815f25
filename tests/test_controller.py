"""NFTSM + ADC law, docs/theory.md §4."""

import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.control.laws import NFTSMController, NFTSMGains
from spacerobot.control.protocols import Reference

Q = np.array([0.0, 0.0, -np.pi / 6, 0.8, 1.7, -2.65])


QDD_REF = np.array([1e-4, -2e-4, 3e-4])


def ref_at(q, qd, qdd=QDD_REF):
    return Reference(q[3:].copy(), qd[3:].copy(), qdd)


@pytest.mark.parametrize("adc", [True, False])
def test_zero_error_gives_computed_torque_feedforward(adc):
    """e = ed = 0: s = 0, R = 0, u1 = h* + D* qdd_md, and everything is finite (edot = 0)."""
    robot = Robot()
    c = NFTSMController(robot, NFTSMGains(adc=adc))
    qd = np.array([0.0, 0.0, 0.0, 0.01, -0.02, 0.03])
    ref = ref_at(Q, qd)
    u, u1, u2, s, sigma = c.law(Q, qd, ref, c.initial_state())
    D_star, h_star = robot.reduced_dynamics(Q, qd)
    assert np.all(np.isfinite([*u, *u1, *u2, *s, *sigma]))
    np.testing.assert_allclose(u1, h_star + D_star @ ref.qdd_md, rtol=1e-12)
    np.testing.assert_array_equal(s, 0.0)
    _, z_next = c(0.0, Q, qd, ref, c.initial_state(), 0.01)
    np.testing.assert_array_equal(z_next, c.initial_state())  # |sigma| = 0: no adaptation


def test_zero_rate_error_needs_no_floor():
    """ed = 0, e != 0: Gamma = beta^-1 g2 |ed|^(g2-1) -> 0 since g2 - 1 = 2/9 > 0 (theory.md eq. (45): the law is nonsingular).

    So sigma = D*^-1 Gamma s = 0 exactly, u2 = -sgn(0) delta_hat = 0, and delta_hat does not adapt.
    """
    robot = Robot()
    c = NFTSMController(robot, NFTSMGains())
    qd = np.zeros(6)
    ref = Reference(Q[3:] - np.array([1e-3, -2e-3, 5e-4]), np.zeros(3), np.zeros(3))
    u, u1, u2, s, sigma = c.law(Q, qd, ref, c.initial_state())
    assert np.all(np.isfinite(np.r_[u, u1, s]))
    assert np.all(s != 0)
    np.testing.assert_array_equal(sigma, 0.0)
    np.testing.assert_array_equal(u2, 0.0)
    np.testing.assert_array_equal(u, u1)
    _, z_next = c(0.0, Q, qd, ref, c.initial_state(), 0.01)
    np.testing.assert_array_equal(z_next, c.initial_state())
    # one joint moving: only that joint's Gamma is non-zero, and sigma follows D*^-1 Gamma s exactly
    qd1 = np.array([0, 0, 0, 2e-3, 0, 0.0])
    _, _, _, s1, sigma1 = c.law(Q, qd1, ref, c.initial_state())
    D_star, _ = robot.reduced_dynamics(Q, qd1)
    g = c.gains
    Gamma = np.array([g.gamma2 / g.beta[0] * 2e-3 ** (g.gamma2 - 1.0), 0.0, 0.0])
    np.testing.assert_allclose(sigma1, np.linalg.solve(D_star, Gamma * s1), rtol=1e-12)

def test_adc_off_and_boundary_layer():
    robot = Robot()
    qd = np.r_[0, 0, 0, 0.02, 0.0, -0.01]
    ref = Reference(Q[3:] + 1e-4, np.zeros(3), np.zeros(3))
    off = NFTSMController(robot, NFTSMGains(adc=False))
    u, u1, u2, _, _ = off.law(Q, qd, ref, off.initial_state())
    np.testing.assert_array_equal(u2, 0.0)
    np.testing.assert_array_equal(u, u1)
    phi = 1e9  # a huge layer: sat(sigma/phi) ~ sigma/phi ~ 0
    bl = NFTSMController(robot, NFTSMGains(boundary_layer=phi))
    _, _, u2, _, sigma = bl.law(Q, qd, ref, bl.initial_state())
    np.testing.assert_allclose(u2, -sigma / phi * bl.initial_state(), rtol=1e-12)


def test_slope_compensation():
    robot = Robot()
    qd = np.r_[0, 0, 0, 0.02, 0.0, -0.01]
    ref = Reference(Q[3:] + 1e-4, np.zeros(3), np.zeros(3))
    c1 = NFTSMController(robot, NFTSMGains(), k=(1, 1, 1))
    c2 = NFTSMController(robot, NFTSMGains(), k=(2, 4, 0.5))
    u1 = c1.law(Q, qd, ref, c1.initial_state())[0]
    u2 = c2.law(Q, qd, ref, c2.initial_state())[0]
    np.testing.assert_allclose(u2 * np.array([2, 4, 0.5]), u1, rtol=1e-12)
