"""Reactionless capture on a spatial robot (docs/theory.md §10.11, eqs. (71)-(78)).

The 7-DoF satellite catches a drifting, spinning target in the reference loop
within 1 mm and 0.02 m/s at T_c with its attitude held to 1e-4 rad; the
analytic rates (Jdot, qdd_md in both branches) against central differences;
the damped branch tends to the undamped one; out-of-reach targets and short
arms are refused; a plant that cannot follow misses.
"""
from pathlib import Path

import numpy as np
import pytest

from spatial_cases import random_urdf, rel_err
from test_spatial_closed_loop import DZ7, N7, attitude_deviation, nftsm7
from spacerobot.control.deadzone import DeadZone
from spacerobot.model.robot import Robot
from spacerobot.model.urdf import load_urdf
from spacerobot.plan.capture import (
    MIN_SPATIAL_CAPTURE_JOINTS, SpatialCapturePlanner, SpatialTarget, check_reachable, reach_sphere,
)
from spacerobot.sim.reference import simulate
from spacerobot.sim.rk4 import rk4_step
from spacerobot.study.metrics import capture_miss, capture_summary

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
QC = np.array([0.659, -1.746, 1.884, 1.834, 1.524, 1.736, -1.383])
"""A pose found by scanning (seed 1, 300 poses): the row-normalised sigma_min of [G_w; J*_v] stays >= 0.045 along
the path below, with joint rates <= 0.05 rad/s (most poses of this arm pass near a singularity: sigma ~ 1e-3)."""
OFFSET = np.array([0.0628, -0.0929, -0.0997])
"""Target centre minus the initial end-effector position [m]."""


@pytest.fixture(scope="module")
def sat():
    return Robot(load_urdf(EXAMPLES / "seven_dof_satellite.urdf", spatial=True))


def start(robot):
    q0 = robot.neutral()
    q0[7:] = QC
    return q0


def target(robot, T_c=6.0, **kw):
    args = dict(center=tuple(robot.end_effector(start(robot)) + OFFSET), velocity=(0.005, 0.005, -0.003),
                spin_axis=(0.3, -0.2, 1.0), spin_rate=0.05, grasp_offset=(0.1, 0.0, 0.0), capture_time=T_c)
    args.update(kw)
    return SpatialTarget(**args)


def test_target_motion_is_a_drift_and_a_spin_about_the_axis():
    tgt = SpatialTarget(center=(1.0, 2.0, 3.0), velocity=(0.1, 0.0, -0.2), spin_axis=(0.0, 0.0, 2.0), spin_rate=0.5,
                        grasp_offset=(0.3, 0.0, 0.0), capture_time=4.0)
    t = np.array([0.0, 1.0, 2.5])
    p, v, a = tgt.grasp(t)
    ang = 0.5 * t
    np.testing.assert_allclose(p, np.c_[1 + 0.1 * t + 0.3 * np.cos(ang), 2 + 0.3 * np.sin(ang), 3 - 0.2 * t], atol=1e-15)
    e = 1e-6
    np.testing.assert_allclose(v, (tgt.grasp(t + e)[0] - tgt.grasp(t - e)[0]) / (2 * e), atol=1e-9)
    np.testing.assert_allclose(a, (tgt.grasp(t + e)[1] - tgt.grasp(t - e)[1]) / (2 * e), atol=1e-8)
    pd, vd, _ = tgt.desired(np.array([0.0, 4.0, 5.0]), d0=(0.1, -0.2, 0.3))
    np.testing.assert_allclose(pd[0], tgt.grasp(0.0)[0] + [0.1, -0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(pd[1:], tgt.grasp(np.array([4.0, 5.0]))[0], atol=1e-15)
    np.testing.assert_allclose(vd[1:], tgt.grasp(np.array([4.0, 5.0]))[1], atol=1e-15)
    with pytest.raises(ValueError, match="spin_axis"):
        SpatialTarget(spin_axis=(0, 0, 0), spin_rate=0.1)


def test_analytic_rates_match_central_differences(sat):
    """Jdot (eq. (76)) and qdd_md (eq. (77)), undamped and damped (with dlambda/dt), against central differences."""
    q0 = start(sat)
    for thr, lam_max in ((0.0, 0.0), (0.5, 0.05)):
        pl = SpatialCapturePlanner(sat, target(sat), q0, damping_threshold=thr, damping_max=lam_max)
        z = pl.initial_state(QC)
        for k in range(100):
            z = rk4_step(pl.derivative, k * 0.01, z, 0.01)
        t = 1.0
        qd, qdd, (sigma, lam) = pl._evaluate(t, z, True)
        assert (lam > 0) == (thr > 0) and sigma < thr + (thr == 0)
        e = 1e-5
        fd = (pl.derivative(t + e, z + e * qd) - pl.derivative(t - e, z - e * qd)) / (2 * e)
        assert rel_err(qdd, fd) <= 1e-6, (thr, rel_err(qdd, fd))
        q = pl.planned_configuration(z)
        G = pl._G(q, False)[0]
        nu = np.r_[-G @ qd, qd]
        Jfd = (sat.end_effector_jacobian(sat.integrate(q, nu, 1e-6))
               - sat.end_effector_jacobian(sat.integrate(q, nu, -1e-6))) / 2e-6
        assert rel_err(pl._jacobian_rate(q, nu, sat.end_effector(q)), Jfd) <= 1e-7


def test_plan_holds_the_attitude_rows_exactly_and_tracks_the_path(sat):
    """Along the plan G_w qd_md = 0 to rounding (both branches) and the planned end effector follows p_d."""
    q0 = start(sat)
    tgt = target(sat)
    pl = SpatialCapturePlanner(sat, tgt, q0, damping_threshold=0.0)
    z = pl.initial_state(QC)
    for k in range(600):
        qd = pl.derivative(k * 0.01, z)
        Gw = pl._G(pl.planned_configuration(z), False)[0][3:6]
        assert np.abs(Gw @ qd).max() <= 1e-13 * np.abs(Gw).max() * np.abs(qd).max()
        z = rk4_step(pl.derivative, k * 0.01, z, 0.01)
    qp = pl.planned_configuration(z)
    assert np.linalg.norm(sat.end_effector(qp) - tgt.grasp(6.0)[0]) <= 1e-6
    np.testing.assert_allclose(sat.center_of_mass(qp), sat.center_of_mass(q0), atol=1e-12)  # CoM fixed (eq. (74))


def test_damped_branch_tends_to_the_undamped_one(sat):
    q0 = start(sat)
    z = QC + 0.01
    exact = SpatialCapturePlanner(sat, target(sat), q0, damping_threshold=0.0)._evaluate(0.5, z, True)
    gaps = []
    for lam_max in (1e-2, 1e-3, 1e-4):
        damped = SpatialCapturePlanner(sat, target(sat), q0, damping_threshold=0.5, damping_max=lam_max)._evaluate(0.5, z, True)
        assert damped[2][1] > 0
        gaps.append((rel_err(damped[0], exact[0]), rel_err(damped[1], exact[1])))
    assert gaps[-1][0] <= 1e-6 and gaps[-1][1] <= 1e-6, gaps
    assert gaps[0][0] > 50 * gaps[1][0] > 50 * 50 * gaps[2][0] * 0.5, gaps  # ~ lambda^2


def test_capture_of_a_drifting_spinning_target_in_the_reference_loop(sat):
    """1 mm and 0.02 m/s at T_c, base attitude within 1e-4 rad (NFTSM + ADC, joint dead zone, start at rest).

    Measured: 0.5 um, 0.5 mm/s and 6e-6 rad at T_c = 10 s; T_c = 4 s here to save time.
    """
    q0 = start(sat)
    tgt = target(sat, T_c=4.0)
    pl = SpatialCapturePlanner(sat, tgt, q0, damping_threshold=0.01, damping_max=0.02)
    assert check_reachable(sat, tgt, q0, 4.1, 0.01) is None
    dz = DeadZone(k=(1.0,) * N7, d_plus=tuple(DZ7), d_minus=tuple(-DZ7))
    res = simulate(sat, dz, pl, nftsm7(sat), q0, np.zeros(13), 0.01, 410)
    assert res.status == "ok" and res.sigma_min is not None and np.nanmin(res.sigma_min) > 0.01
    summary = capture_summary(sat, pl, res, warn=False, position_tolerance=tgt.position_tolerance,
                              speed_tolerance=tgt.speed_tolerance)
    assert summary["capture_within_tolerance"] is True and capture_miss(summary) is None
    assert summary["capture_position_error_m"] <= 1e-3 and summary["capture_relative_speed_m_s"] <= 0.02
    assert attitude_deviation(res.q).max() <= 1e-4
    assert np.linalg.norm(res.q[-1, :3] - res.q[0, :3]) > 1e-4  # the base translates (only its attitude is held)
    # a plant that cannot follow (dead zone, no compensation, a weak law) misses: the case's status is then "missed"
    off = simulate(sat, dz, pl, nftsm7(sat, adc=False), q0, np.zeros(13), 0.01, 410)
    missed = capture_summary(sat, pl, off, warn=False, position_tolerance=tgt.position_tolerance,
                             speed_tolerance=tgt.speed_tolerance)
    assert missed["capture_within_tolerance"] is False and "missed the capture at t = 4 s" in capture_miss(missed)


def test_out_of_reach_targets_and_short_arms_are_refused(sat, tmp_path):
    q0 = start(sat)
    centre, r_out = reach_sphere(sat, q0)
    far = target(sat, center=tuple(centre + np.array([r_out + 0.5, 0.0, 0.0])))
    msg = check_reachable(sat, far, q0, 6.0, 0.01)
    assert msg is not None and "leaves the arm's reach" in msg
    # the ball is an outer bound: every configuration's end effector lies in it (zero momentum, attitude held)
    rng = np.random.default_rng(2)
    pl = SpatialCapturePlanner(sat, target(sat), q0)
    for _ in range(20):
        qp = pl.planned_configuration(rng.uniform(-np.pi, np.pi, N7))
        assert np.linalg.norm(sat.end_effector(qp) - centre) <= r_out + 1e-12
    five = Robot(load_urdf(random_urdf(tmp_path / "r5.urdf", 5, seed=5), spatial=True))
    with pytest.raises(ValueError, match=f"at least {MIN_SPATIAL_CAPTURE_JOINTS} joints.*got 5"):
        SpatialCapturePlanner(five, target(sat), five.neutral())
    with pytest.raises(ValueError, match="n >= 9 joints"):
        SpatialCapturePlanner(sat, target(sat), q0, orientation=True)
    with pytest.raises(ValueError, match="needs a SpatialRobot"):
        SpatialCapturePlanner(Robot(), target(sat), np.zeros(6))
