"""Structural physics of D(q) and h(q, qd): docs/theory.md §1.2, §1.4."""
import numpy as np
import pytest

from conftest import random_states
from spacerobot import Robot
from spacerobot.plan.rns import attitude_row

STATES = list(random_states(20, seed=3))


def christoffel(robot, q, qd):
    """C_kj = sum_i 1/2 (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k) qd_i (theory.md eq. (1a))."""
    dD = np.zeros((6, 6, 6))
    dD[2:] = robot.mass_matrix_partials(q)  # D does not depend on x0, y0
    # dD[i, k, j] = dD_kj / dq_i
    return 0.5 * (
        np.einsum("ikj,i->kj", dD, qd) + np.einsum("jki,i->kj", dD, qd) - np.einsum("kij,i->kj", dD, qd)
    )


def fd(fun, q, eps=1e-6):
    """Central differences of ``fun`` along each coordinate, shape (6, ...)."""
    out = []
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = eps
        out.append((fun(q + dq) - fun(q - dq)) / (2 * eps))
    return np.array(out)


@pytest.mark.parametrize("q,qd", STATES[:8])
def test_mass_matrix_symmetric_positive_definite(robot, q, qd):
    D = robot.mass_matrix(q)
    assert np.array_equal(D, D.T)
    assert np.linalg.eigvalsh(D).min() > 0
    assert D[0, 0] == pytest.approx(robot.params.total_mass) and D[0, 1] == 0.0  # theory.md eq. (1b)


@pytest.mark.parametrize("q,qd", STATES[:8])
def test_bias_is_christoffel_and_Ddot_minus_2C_is_skew(robot, q, qd):
    C = christoffel(robot, q, qd)
    np.testing.assert_allclose(C @ qd, robot.bias(q, qd), rtol=1e-10, atol=1e-10 * np.abs(C).max())
    Ddot = np.einsum("ikj,i->kj", np.concatenate([np.zeros((2, 6, 6)), robot.mass_matrix_partials(q)]), qd)
    N = Ddot - 2 * C
    assert np.abs(N + N.T).max() <= 1e-10 * np.abs(N).max()
    assert np.abs(N).max() > 1e-3  # the check is not vacuous


@pytest.mark.parametrize("q,qd", STATES[:5])
def test_mass_matrix_partials_match_central_differences(robot, q, qd):
    num = fd(robot.mass_matrix, q)
    assert np.abs(num[:2]).max() < 1e-6  # no dependence on x0, y0
    np.testing.assert_allclose(robot.mass_matrix_partials(q), num[2:], rtol=1e-6, atol=1e-6)


def body_velocities(robot, q, qd, eps=1e-6):
    """CoM positions and velocities by central differences of the points kernel along qd."""
    def coms(x):
        pts = robot.points(x)
        return np.array([pts[f"C{i}"] for i in range(robot.n_joints + 1)])

    return coms(q), (coms(q + eps * qd) - coms(q - eps * qd)) / (2 * eps)


@pytest.mark.parametrize("q,qd", STATES[:8])
def test_energy_and_momentum_equal_direct_sums_over_bodies(robot, params, q, qd):
    r, v = body_velocities(robot, q, qd)
    m, J = np.array(params.masses), np.array(params.inertias)
    omega = np.cumsum(qd[2:])  # phi_i_dot = th0_dot + ... + thi_dot
    T = 0.5 * np.sum(m * np.sum(v**2, axis=1)) + 0.5 * np.sum(J * omega**2)
    P = m @ v
    L = np.sum(m * (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0])) + J @ omega
    assert robot.kinetic_energy(q, qd) == pytest.approx(T, rel=1e-8)
    assert robot.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ robot.mass_matrix(q) @ qd, rel=1e-12)
    np.testing.assert_allclose(robot.momentum(q, qd), [*P, L], rtol=1e-8, atol=1e-8 * np.abs([*P, L]).max())


def test_spec_test_values():
    """The reference values of theory.md §9 at q(0) with the paper's parameters (m3 = 21.9 kg, b = l/2)."""
    D = Robot().mass_matrix([0, 0, -np.pi / 6, 0.8, 1.7, -2.65])
    assert D[0, 0] == pytest.approx(1509.4, abs=1e-9)
    np.testing.assert_allclose(D[2, :3], [-8.056, 50.048, 7130.61], atol=6e-3)
    np.testing.assert_allclose(D[2, 3:], [20.950, 5.734, 2.492], atol=6e-4)


@pytest.mark.parametrize("q,qd", STATES[:4])
def test_locked_joints_give_one_rigid_body(robot, params, q, qd):
    """With the joints locked, D_b is the composite rigid body's inertia about C0."""
    r, _ = body_velocities(robot, q, qd)
    m, J = np.array(params.masses), np.array(params.inertias)
    M = m.sum()
    c = m @ (r - r[0]) / M  # composite CoM relative to C0
    J_C0 = J.sum() + np.sum(m * np.sum((r - r[0]) ** 2, axis=1))
    expected = np.array([[M, 0, -M * c[1]], [0, M, M * c[0]], [-M * c[1], M * c[0], J_C0]])
    np.testing.assert_allclose(robot.mass_matrix(q)[:3, :3], expected, rtol=1e-10)
    # a pure base motion of the locked robot only feels the rigid-body centrifugal force
    qd_base = np.concatenate([qd[:3], np.zeros(3)])
    h_b = robot.bias(q, qd_base)[:3]
    w = qd[2]
    np.testing.assert_allclose(h_b, [-M * w**2 * c[0], -M * w**2 * c[1], 0.0], atol=1e-9 * M)


@pytest.mark.parametrize("mode", ["paper", "exact"])
def test_attitude_row_independent_of_base_pose(robot, mode):
    rng = np.random.default_rng(4)
    q_m = np.array([0.8, 1.7, -2.65])
    g_ref = attitude_row(robot.mass_matrix(np.r_[0, 0, 0, q_m]), None, mode)[0]
    for _ in range(10):
        base = np.r_[rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi)]
        g = attitude_row(robot.mass_matrix(np.r_[base, q_m]), None, mode)[0]
        np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-12 * np.abs(g_ref).max())


def test_forward_dynamics_inverts_the_equation_of_motion(robot):
    for q, qd in STATES[:5]:
        tau = np.array([2.0, -1.0, 0.5])
        qdd = robot.forward_dynamics(q, qd, tau)
        lhs = robot.mass_matrix(q) @ qdd + robot.bias(q, qd)
        np.testing.assert_allclose(lhs, np.r_[0, 0, 0, tau], atol=1e-9)


def test_reduced_dynamics_match_base_elimination(robot):
    q, qd = STATES[0]
    tau = np.array([1.0, 2.0, -3.0])
    D_star, h_star = robot.reduced_dynamics(q, qd)
    qdd = robot.forward_dynamics(q, qd, tau)
    np.testing.assert_allclose(D_star @ qdd[3:] + h_star, tau, atol=1e-9)
    assert np.linalg.eigvalsh(D_star).min() > 0
