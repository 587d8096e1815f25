"""The reference loop and the RNS planner on spatial robots (docs/theory.md §10.8-§10.10, eqs. (65)-(70)).

Physics, not shapes: Pdot against a finite difference of P along the plan, the
projector's algebra, a zero-momentum ride on the plan that keeps the base
still, the planar special case against the planar loop, momentum conservation
of a closed-loop run, the 7-DoF satellite under NFTSM + ADC with a dead zone,
and the Lie-group step's convergence.
"""
from pathlib import Path

import numpy as np
import pytest

from spatial_cases import planar_params_as_spatial, planar_to_spatial, rel_err, spatial_to_planar
from spacerobot.control.deadzone import DeadZone
from spacerobot.control.laws import BaselineController, ComputedTorqueGains, NFTSMController, NFTSMGains
from spacerobot.model.family import family, is_spatial, stays_planar
from spacerobot.model.robot import Robot
from spacerobot.model.spatial_robot import quat_multiply
from spacerobot.model.urdf import load_urdf
from spacerobot.plan.rns import (
    PLANAR_SPATIAL_ROWS, SPATIAL_ROWS, RNSPlanner, projector, projector_rate, rows_projector, rows_projector_rate,
)
from spacerobot.sim.reference import simulate, spatial_plant_rhs
from spacerobot.sim.rk4 import lie_rk4_step, rk4_step

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
N7 = 7
Q7 = np.array([0.3, 0.6, -0.2, 1.2, 0.4, 0.8, -0.3])
"""A bent pose of the satellite's S-R-S arm (away from the stretched singularity at th = 0)."""
XI7 = np.array([0.02, -0.015, 0.02, 0.01, -0.02, 0.015, 0.01])
"""xi [rad/s]: the joints travel 0.44 rad in 20 s (about 80 degrees in 66 s)."""
DZ7 = np.array([20.0, 20.0, 10.0, 10.0, 2.0, 2.0, 0.5])
"""Dead bands [N m] in proportion to the joints' reduced inertias D*_ii (105 .. 0.035 kg m^2 at Q7)."""


@pytest.fixture(scope="module")
def sat():
    return Robot(load_urdf(EXAMPLES / "seven_dof_satellite.urdf", spatial=True))


def attitude_deviation(q_rows) -> np.ndarray:
    """Angle of R0(0)^T R0(t) [rad] per row of q = [r0, quat (x, y, z, w), th] (theory.md §10.1)."""
    q_rows = np.atleast_2d(q_rows)
    c0 = np.r_[-q_rows[0, 3:6], q_rows[0, 6]]
    rel = np.array([quat_multiply(c0, q[3:7]) for q in q_rows])
    return 2.0 * np.arctan2(np.linalg.norm(rel[:, :3], axis=1), np.abs(rel[:, 3]))


def nftsm7(robot, dh0=1.2 * DZ7, adc=True):
    g = NFTSMGains(alpha=(2.0,) * N7, beta=(5.0,) * N7, mu1=(2.0,) * N7, mu2=(2.0,) * N7, delta_hat0=tuple(dh0), adc=adc)
    return NFTSMController(robot, g, k=(1.0,) * N7)


def on_plan_state(robot, planner, q_m):
    """A zero-momentum state moving with the plan: ``th_dot = P xi``, ``[v_b; w_b] = -G th_dot``."""
    q0 = robot.neutral()
    q0[7:] = q_m
    qd = planner.rate(q_m)
    D = robot.mass_matrix(q0)
    return q0, np.r_[-np.linalg.solve(D[:6, :6], D[:6, 6:] @ qd), qd]


# ------------------------------------------------------------------ family helper
def test_family_sizes(sat):
    fam = family(sat)
    assert is_spatial(sat) and fam.spatial and (fam.base_q, fam.base_v, fam.n_q, fam.n_v) == (7, 6, 14, 13)
    assert fam.attitude_rows == 3 and fam.n_momentum == 6
    planar = Robot()
    fp = family(planar)
    assert not is_spatial(planar) and (fp.base_q, fp.base_v, fp.n_q, fp.attitude_rows, fp.n_momentum) == (3, 3, 6, 1, 3)
    with pytest.raises(ValueError, match="Robot or a SpatialRobot"):
        family(object())
    assert not stays_planar(sat) and not stays_planar(planar)
    assert stays_planar(Robot(planar_params_as_spatial(load_urdf(EXAMPLES / "four_link.urdf"))))


# ------------------------------------------------------------------ RNS planner in 3-D
def test_projector_is_the_null_space_of_the_attitude_rows(sat):
    """G_w P = 0, P = P^T = P^2 with rank n - 3, at random configurations (eq. (66))."""
    planner = RNSPlanner(sat, XI7)
    assert planner.rows == SPATIAL_ROWS and planner.mode == "exact"
    rng = np.random.default_rng(3)
    for _ in range(5):
        Gw = planner.coupling_row(rng.uniform(-np.pi, np.pi, N7))
        P, Gp = rows_projector(Gw)
        assert Gw.shape == (3, N7) and np.abs(Gw).max() > 1e-3
        assert np.abs(Gw @ P).max() <= 1e-14 * np.abs(Gw).max()
        assert np.abs(P - P.T).max() <= 1e-13 and np.abs(P @ P - P).max() <= 1e-12
        assert np.linalg.matrix_rank(P, tol=1e-9) == N7 - 3
        np.testing.assert_allclose(Gp, np.linalg.pinv(Gw), rtol=1e-10, atol=1e-12 * np.abs(Gp).max())


def test_rows_projector_with_one_row_is_the_planar_projector():
    """The 3-D formulas (66), (69) with one row are the planar (14), (44) (the special case of theory.md §10.10)."""
    rng = np.random.default_rng(5)
    for n in (3, 5):
        g, gd = rng.normal(size=n), rng.normal(size=n)
        P, Gp = rows_projector(g[None, :])
        np.testing.assert_allclose(P, projector(g), rtol=0, atol=1e-14)
        np.testing.assert_allclose(rows_projector_rate(Gp, gd[None, :], P), projector_rate(g, gd), rtol=0, atol=1e-13)


def test_pdot_matches_a_central_difference_of_p_along_the_plan(sat):
    """Pdot (eq. (69)) and qdd_md = Pdot xi equal d/dt of P and of P xi along the plan to 1e-6 relative."""
    planner = RNSPlanner(sat, XI7)
    z = planner.initial_state(Q7)
    for k in range(300):  # 3 s along the plan
        z = rk4_step(planner.derivative, k * 0.01, z, 0.01)
    qd, qdd = planner.rate_and_accel(z)
    P, Gp = rows_projector(planner.coupling_row(z))
    d = qd / np.linalg.norm(qd)
    eps = 1e-4  # [rad] along the unit direction of the motion

    def P_at(qm):
        return rows_projector(planner.coupling_row(qm))[0]

    Pdot_fd = (P_at(z + eps * d) - P_at(z - eps * d)) / (2 * eps) * np.linalg.norm(qd)
    Gw, dGw = planner._spatial_rows(z, True)
    Pdot = rows_projector_rate(Gp, np.tensordot(qd, dGw, axes=1), P)
    assert rel_err(Pdot, Pdot_fd) <= 1e-6
    qdd_fd = (planner.rate(z + eps * d) - planner.rate(z - eps * d)) / (2 * eps) * np.linalg.norm(qd)
    assert rel_err(qdd, qdd_fd) <= 1e-6
    assert np.abs(qdd).max() > 1e-6  # the plan does accelerate


def test_zero_momentum_ride_on_the_plan_keeps_the_base_still(sat):
    """Joints following qd_md exactly, the base moving by -G qd_md: w_b at rounding, attitude deviation < 1e-10 rad in 10 s.

    The configuration is stepped on the Lie group with the RK4 average of the
    stage velocities ``[-G qd_md; qd_md]`` (the planner's own RK4 stages).
    """
    planner = RNSPlanner(sat, XI7)
    q = sat.neutral()
    q[7:] = Q7
    h, w_max, scale = 0.01, 0.0, 0.0

    def velocity(qm):
        qq = sat.neutral()
        qq[7:] = qm
        D = sat.mass_matrix(qq)
        qd = planner.rate(qm)
        return np.r_[-np.linalg.solve(D[:6, :6], D[:6, 6:] @ qd), qd]

    rows = [q.copy()]
    for _ in range(1000):
        z = q[7:]
        k1 = velocity(z)
        k2 = velocity(z + 0.5 * h * k1[6:])
        k3 = velocity(z + 0.5 * h * k2[6:])
        k4 = velocity(z + h * k3[6:])
        v = (k1 + 2 * k2 + 2 * k3 + k4) / 6
        w_max = max(w_max, np.abs(k1[3:6]).max())
        scale = max(scale, np.abs(k1[6:]).max())
        q = sat.integrate(q, v, h)
        rows.append(q.copy())
    dev = attitude_deviation(np.array(rows))
    assert w_max <= 1e-14 * scale, (w_max, scale)
    assert dev.max() < 1e-10, dev.max()
    assert np.abs(q[7:] - Q7).max() > 0.1  # the joints did travel
    assert np.linalg.norm(q[:3]) > 1e-4  # and the base did translate (reactionless only in attitude)


def test_spatial_rns_refuses_paper_mode_and_too_few_joints(sat, tmp_path):
    with pytest.raises(ValueError, match="planar robots only"):
        RNSPlanner(sat, XI7, mode="paper")
    with pytest.raises(ValueError, match="xi: must have 7 values"):
        RNSPlanner(sat, XI7[:3])
    from spatial_cases import random_urdf

    three = Robot(load_urdf(random_urdf(tmp_path / "r3.urdf", 3, seed=3), spatial=True))
    with pytest.raises(ValueError, match=r"3 joints and 3 attitude rows.*no null space"):
        RNSPlanner(three, np.ones(3) * 0.01)


# ------------------------------------------------------------------ the reference loop
def test_planar_special_case_closed_loop_equals_the_planar_loop():
    """A z-axis spatial chain under NFTSM + ADC on the exact RNS row runs as the planar loop does, to rounding.

    examples/four_link.urdf's chain (4 joints, dead zone, ADC), 3 s: theta0,
    x0, y0 and the joints of the spatial run equal the planar run's.
    """
    params = load_urdf(EXAMPLES / "four_link.urdf")
    planar = Robot(params)
    spatial = Robot(planar_params_as_spatial(params))
    assert stays_planar(spatial)
    xi = np.array([0.01, 0.015, 0.02, 0.02])
    dz = DeadZone(k=(1.0,) * 4, d_plus=(35.0, 30.0, 20.0, 10.0), d_minus=(-35.0, -30.0, -20.0, -10.0))
    g = NFTSMGains(alpha=(2.0,) * 4, beta=(5.0,) * 4, mu1=(2.0,) * 4, mu2=(2.0,) * 4, delta_hat0=(37.0, 31.5, 21.0, 10.5))
    q0p, qd0p = np.array([0.1, -0.2, 0.3, 0.4, 0.6, 0.5, 0.4]), np.zeros(7)
    q0s, qd0s = planar_to_spatial(q0p, qd0p)
    n_steps = 300
    pp = RNSPlanner(planar, xi, mode="exact")
    ps = RNSPlanner(spatial, xi)
    assert ps.rows == PLANAR_SPATIAL_ROWS
    rp = simulate(planar, dz, pp, NFTSMController(planar, g, k=(1.0,) * 4), q0p, qd0p, 0.01, n_steps)
    rs = simulate(spatial, dz, ps, NFTSMController(spatial, g, k=(1.0,) * 4), q0s, qd0s, 0.01, n_steps)
    assert rp.status == rs.status == "ok"
    qs = np.array([spatial_to_planar(q, v)[0] for q, v in zip(rs.q, rs.qd)])
    assert np.abs(qs - rp.q).max() <= 1e-10, np.abs(qs - rp.q).max(axis=0)
    assert np.abs(rs.q[:, [2, 3, 4]]).max() <= 1e-13  # z, roll and pitch stay zero
    assert np.abs(rs.q_md - rp.q_md).max() <= 1e-12
    assert rel_err(rs.u, rp.u) <= 1e-8 and rel_err(rs.delta_hat, rp.delta_hat) <= 1e-10
    assert np.abs(rp.q[-1, 3:] - rp.q_md[-1]).max() < 1e-3  # a run that tracks, not a trivial one


def test_closed_loop_spatial_run_conserves_momentum(sat):
    """A tumbling, drifting start under computed torque: the 6 momentum components stay within 1e-9 relative (tau acts between bodies)."""
    planner = RNSPlanner(sat, XI7)
    dz = DeadZone(k=(1.0,) * N7, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    ctl = BaselineController(sat, ComputedTorqueGains(lam=(2.0,) * N7, kp=(4.0,) * N7, kd=(4.0,) * N7,
                                                      delta_hat0=tuple(1.2 * DZ7)), k=(1.0,) * N7)
    q0 = sat.neutral()
    q0[7:] = Q7
    qd0 = np.r_[0.05, -0.02, 0.03, 0.01, -0.02, 0.015, np.zeros(N7)]
    res = simulate(sat, dz, planner, ctl, q0, qd0, 0.01, 200)
    assert res.status == "ok" and res.momentum.shape == (201, 6) and res.q.shape == (201, 14)
    m = res.momentum
    assert np.abs(m[0]).min() > 1.0  # every component non-zero [N s, N m s]
    drift = np.abs(m - m[0]).max(axis=0) / np.abs(m[0])
    assert drift.max() <= 1e-9, drift
    np.testing.assert_allclose(m[0], sat.momentum(q0, qd0), rtol=1e-15)
    assert np.abs(res.tau).max() > DZ7.min()  # the torques did act


def test_seven_dof_satellite_holds_its_attitude_under_nftsm_adc(sat):
    """The 7-DoF satellite on the RNS plan, NFTSM + ADC, joint dead zone: attitude deviation <= 1e-5 rad.

    5 s from a zero-momentum start on the plan (measured 5.7e-6 rad, the
    deviation peaks in the first second as the ADC settles; 20 s gives the same
    peak).  Without the compensator the joints stall in the dead zone: their
    error is two orders larger.
    """
    planner = RNSPlanner(sat, XI7)
    dz = DeadZone(k=(1.0,) * N7, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    q0, qd0 = on_plan_state(sat, planner, Q7)
    np.testing.assert_allclose(sat.momentum(q0, qd0), 0, atol=1e-12)
    res = simulate(sat, dz, planner, nftsm7(sat), q0, qd0, 0.01, 500)
    assert res.status == "ok"
    dev = attitude_deviation(res.q)
    e = np.abs(res.q[:, 7:] - res.q_md)
    assert dev.max() <= 1e-5, dev.max()
    assert e[-100:].max() <= 1e-4  # tracking after the transient
    assert np.abs(res.q_md[-1] - Q7).max() > 0.1
    off = simulate(sat, dz, planner, nftsm7(sat, adc=False), q0, qd0, 0.01, 500)
    assert np.abs(off.q[-100:, 7:] - off.q_md[-100:]).max() > 100 * e[-100:].max()


def test_noise_and_disturbance_act_on_the_joints_of_a_spatial_robot(sat):
    """Joint noise reaches the law through q[7:], qd[6:] (q_meas recorded), the base is measured exactly."""
    planner = RNSPlanner(sat, XI7)
    dz = DeadZone(k=(1.0,) * N7, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    q0, qd0 = on_plan_state(sat, planner, Q7)
    rng = np.random.default_rng(1)
    noise = (rng.normal(size=(21, N7)) * 1e-4, rng.normal(size=(21, N7)) * 1e-4)
    res = simulate(sat, dz, planner, nftsm7(sat), q0, qd0, 0.01, 20, noise=noise)
    np.testing.assert_array_equal(res.q_meas, res.q[:, 7:] + noise[0])
    np.testing.assert_array_equal(res.qd_meas, res.qd[:, 6:] + noise[1])
    clean = simulate(sat, dz, planner, nftsm7(sat), q0, qd0, 0.01, 20)
    assert np.abs(res.u[0] - clean.u[0]).max() > 0


def test_lie_rk4_plant_step_converges_in_10_s(sat):
    """theory.md §10.7: the base attitude after 10 s at h = 0.01 is within 1e-6 rad of an h = 0.001 run.

    The reference loop's plant (:func:`spatial_plant_rhs`, :func:`lie_rk4_step`)
    on a tumbling base under smooth joint torques.
    """
    f = spatial_plant_rhs(sat)
    tau_amp = np.array([4.0, 4.0, 2.0, 2.0, 0.2, 0.2, 0.01])  # [N m]; the roll joints 3, 5 whip up to ~9 rad/s

    def rhs(t, q, v):
        return f(t, q, v, tau_amp * np.sin(0.7 * t + np.arange(N7)))

    def run(h):
        q = sat.neutral()
        q[7:] = Q7
        v = np.r_[0.05, -0.02, 0.03, 0.1, -0.15, 0.125, np.zeros(N7)]
        for k in range(int(round(10.0 / h))):
            q, v = lie_rk4_step(rhs, k * h, q, v, h, sat._integrate)
        return q

    coarse, fine = run(0.01), run(0.001)
    err = attitude_deviation(np.array([fine, coarse]))[1]
    assert err <= 1e-6, err  # measured 7.3e-8 rad
    assert attitude_deviation(np.array([sat.neutral(), fine]))[1] > 1.0  # the base did tumble (2.0 rad)
    assert np.abs(fine[7:] - Q7).max() > 1.0  # and the joints travel


class _UserNFTSM(NFTSMController):
    """A user controller (not exactly a built-in type, so called through the user-code checks) equal to the law."""


class _Blowup:
    def initial_state(self):
        return np.zeros(N7)

    def __call__(self, t, q, qd, ref, z, h):
        assert q.shape == (14,) and qd.shape == (13,)
        return np.full(N7, 1e9 if t > 0.05 else 0.0), z


class _WrongSize(_Blowup):
    def __call__(self, t, q, qd, ref, z, h):
        return np.zeros(3), z


def test_user_controllers_and_checks_on_a_spatial_robot(sat):
    """A user law sees q (7 + n), qd (6 + n) and runs as the built-in does; divergence and bad returns end the run."""
    planner = RNSPlanner(sat, XI7)
    dz = DeadZone(k=(1.0,) * N7, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    q0, qd0 = on_plan_state(sat, planner, Q7)
    g = nftsm7(sat).gains
    built = simulate(sat, dz, planner, NFTSMController(sat, g, k=(1.0,) * N7), q0, qd0, 0.01, 30)
    user = simulate(sat, dz, planner, _UserNFTSM(sat, g, k=(1.0,) * N7), q0, qd0, 0.01, 30)
    for name in ("q", "qd", "u", "tau", "delta_hat", "momentum", "parts"):
        np.testing.assert_array_equal(getattr(user, name), getattr(built, name))
    bad = simulate(sat, dz, planner, _Blowup(), q0, qd0, 0.01, 100)
    assert bad.status == "diverged" and bad.diverged_values["channel"] == "qd" and 0.05 < bad.diverged_at < 1.0
    assert np.isfinite(bad.q).all() and bad.q.shape[1] == 14
    wrong = simulate(sat, dz, planner, _WrongSize(), q0, qd0, 0.01, 10)
    assert wrong.status == "controller_error" and "shape (3,)" in wrong.message and "(7,)" in wrong.message
