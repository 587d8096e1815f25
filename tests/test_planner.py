"""RNS planner, docs/theory.md §3."""
import numpy as np
import pytest

from spacerobot import Robot
from spacerobot.sim.rk4 import integrate_fixed
from spacerobot.plan.rns import RNSPlanner, attitude_row, projector

Q_M0 = np.array([0.8, 1.7, -2.65])  # theory.md §9
XI0 = np.array([0.03, 0.02, 0.02])
MODES = ["paper", "exact"]


@pytest.mark.parametrize("mode", MODES)
def test_projector_is_symmetric_idempotent_rank2_and_annihilates_g(mode):
    pl = RNSPlanner(Robot(), XI0, mode)
    for q_m in np.random.default_rng(0).uniform(-3, 3, (10, 3)):
        g = pl.coupling_row(q_m)
        B = projector(g)
        np.testing.assert_allclose(B, B.T, atol=1e-15)
        np.testing.assert_allclose(B @ B, B, atol=1e-14)
        assert np.linalg.matrix_rank(B, tol=1e-10) == 2
        assert np.abs(g @ B).max() <= 1e-14 * np.abs(g).max()


@pytest.mark.parametrize("mode", MODES)
def test_analytic_qdd_md_matches_central_differences(mode):
    pl = RNSPlanner(Robot(), XI0, mode)
    for q_m in [Q_M0, np.array([0.44, 2.4, -1.9]), np.array([-1.0, 0.5, 2.0])]:
        qd, qdd = pl.rate_and_accel(q_m)
        eps = 1e-5
        num = (pl.rate(q_m + eps * qd) - pl.rate(q_m - eps * qd)) / (2 * eps)
        np.testing.assert_allclose(qdd, num, rtol=1e-6, atol=1e-12)
        assert np.abs(qdd).max() > 1e-8  # not trivially zero


@pytest.mark.parametrize("mode", MODES)
def test_reaction_F_RNS_vanishes(mode):
    """d/dt (g B xi) = (g Bdot + gdot B) xi = 0 along the plan (theory.md eq. (44a))."""
    robot = Robot()
    pl = RNSPlanner(robot, XI0, mode)
    qd, qdd = pl.rate_and_accel(Q_M0)
    eps = 1e-6
    gdot = (pl.coupling_row(Q_M0 + eps * qd) - pl.coupling_row(Q_M0 - eps * qd)) / (2 * eps)
    g = pl.coupling_row(Q_M0)
    terms = np.array([g @ qdd, gdot @ qd])
    assert np.abs(terms).min() > 0  # both parts of F_RNS are present ...
    assert abs(terms.sum()) <= 1e-7 * np.abs(terms).max()  # ... and cancel (to finite-difference accuracy)


def momentum_constrained_plan(mode, T=66.0, h=0.01):
    """Integrate the plan kinematically: joints at qd_md, base at -D_b^-1 D_bm qd_md (zero momentum)."""
    robot = Robot()
    pl = RNSPlanner(robot, XI0, mode)

    def f(t, q):
        D = robot.mass_matrix(q)
        qd_m = pl.rate(q[3:])
        return np.r_[-np.linalg.solve(D[:3, :3], D[:3, 3:] @ qd_m), qd_m]

    return integrate_fixed(f, np.r_[0.0, 0.0, -np.pi / 6, Q_M0], h, round(T / h))


def test_exact_plan_leaves_base_attitude_still():
    qs = momentum_constrained_plan("exact")
    assert np.abs(qs[:, 2] - qs[0, 2]).max() <= 1e-9
    assert np.abs(qs[:, :2]).max() > 1e-4  # the base does translate


def test_paper_plan_drifts_more_than_exact():
    """Row 3 of D_bm ignores the base-translation coupling (theory.md eq. (9a)): drift ~1e-5 rad."""
    drift = np.abs(np.diff(momentum_constrained_plan("paper")[:, 2][[0, -1]]))[0]
    assert 1e-6 < drift < 1e-4


@pytest.mark.parametrize("mode", MODES)
def test_attitude_row_derivative_matches_fd(mode):
    robot = Robot()
    q = np.r_[0.3, -0.2, 0.4, Q_M0]
    g, dg = attitude_row(robot.mass_matrix(q), robot.mass_matrix_partials(q), mode)
    for j in range(3):
        dq = np.zeros(6)
        dq[3 + j] = 1e-6
        num = (attitude_row(robot.mass_matrix(q + dq), None, mode)[0] - attitude_row(robot.mass_matrix(q - dq), None, mode)[0]) / 2e-6
        np.testing.assert_allclose(dg[j], num, rtol=1e-6, atol=1e-9 * np.abs(g).max())


def test_accel_check_warns_when_limit_exceeded():
    pl = RNSPlanner(Robot(), XI0, "paper", accel_limit_deg_s2=0.001)
    with pytest.warns(UserWarning, match=r"exceeds \(qdd_m\)_in"):
        assert not pl.check_accel(np.array([0.003, 0.007, 0.011]))
    assert RNSPlanner(Robot(), XI0).check_accel(np.array([0.003, 0.007, 0.011]))


def test_unknown_mode():
    with pytest.raises(ValueError, match="planner mode must be one of"):
        RNSPlanner(Robot(), XI0, "nullspace")
