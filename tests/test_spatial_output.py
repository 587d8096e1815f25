"""Time series, summary and figures of a spatial run: what each column means, checked independently."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacerobot.model.spatial_robot import SpatialRobot
from spacerobot.model.spatial_urdf import load_spatial_urdf
from spacerobot.sim.reference import SimResult
from spacerobot.sim.rk4 import lie_rk4_step
from spacerobot.study import spatial_output as so
from spacerobot.study.case import result_columns, timeseries_table
from spacerobot.study.plots import case_figures

from test_spatial_config import URDF


def random_quats(rng, m, scale):
    """m unit quaternions (x, y, z, w) of rotation vectors of size up to ``scale`` about random axes."""
    rv = rng.normal(size=(m, 3))
    rv *= (scale * rng.uniform(0, 1, m) / np.linalg.norm(rv, axis=1))[:, None]
    return Rotation.from_rotvec(rv).as_quat()  # scipy: scalar last, as spacerobot


@pytest.mark.parametrize("scale", [1e-9, 1e-4, 0.5, 3.1])
def test_the_readable_attitude_is_the_rotation_vector_of_R0_0_T_R0_t(scale):
    rng = np.random.default_rng(7)
    quat = random_quats(rng, 200, scale)
    quat = (Rotation.from_quat(quat) * Rotation.from_rotvec([0.3, -1.2, 2.0])).as_quat()  # R0(t) = R_k R_base
    quat[0] = Rotation.from_rotvec([0.3, -1.2, 2.0]).as_quat()
    quat[::3] *= -1.0  # the same rotations: the sign of a quaternion must not matter
    R = Rotation.from_quat(quat).as_matrix()
    expected = Rotation.from_matrix(np.einsum("ji,kjl->kil", R[0], R)).as_rotvec()  # R0(0)^T R0(t)
    got = so.attitude_rotvec(quat)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(so.attitude_angle(quat), np.linalg.norm(expected, axis=1), rtol=1e-9, atol=1e-15)
    assert got[0].tolist() == [0.0, 0.0, 0.0]
    assert (so.attitude_angle(quat) <= math.pi).all()


def torque_run(robot, q0, steps=300, h=0.01, amp=0.3):
    """An open-loop run of the plant under smooth joint torques (RKMK4), recorded as the loops record it."""
    n = robot.n_joints
    q, v = np.array(q0, float), np.zeros(robot.nv)
    rows = []
    work = 0.0
    t = np.arange(steps + 1) * h
    for k in range(steps + 1):
        tau = amp * np.sin(0.7 * t[k] + np.arange(n))
        rows.append((q.copy(), v.copy(), tau, work))
        if k < steps:
            q1, v1 = lie_rk4_step(lambda tt, qq, vv: robot.forward_dynamics(qq, vv, tau), t[k], q, v, h, robot.integrate)
            work += float(tau @ (q1[7:] - q[7:]))
            q, v = q1, v1
    Q = np.array([r[0] for r in rows])
    V = np.array([r[1] for r in rows])
    U = np.array([r[2] for r in rows])
    M = np.array([robot.momentum(a, b) for a, b in zip(Q, V)])
    E = np.array([robot.kinetic_energy(a, b) for a, b in zip(Q, V)])
    q_md = Q[:, 7:] + 1e-3 * np.sin(t)[:, None]
    return SimResult(t, Q, V, q_md, V[:, 6:], np.zeros_like(q_md), U, U, np.full_like(U, 2.0), M, E,
                     np.array([r[3] for r in rows]))


@pytest.fixture(scope="module")
def run():
    robot = SpatialRobot(load_spatial_urdf(URDF))
    q0 = robot.neutral()
    q0[3:7] = Rotation.from_rotvec([0.2, -0.1, 0.4]).as_quat()
    q0[:3] = [0.5, -0.3, 0.2]
    q0[7:] = [0.3, -0.5, 0.2, 1.0, -0.1, 0.4, 0.0]
    return robot, torque_run(robot, q0)


def test_the_columns_mean_what_they_say(run):
    robot, res = run
    cols = result_columns(res)
    table = timeseries_table(res, robot)
    assert table.shape == (res.t.size, len(cols)) and len(set(cols)) == len(cols)
    c = {name: table[:, i] for i, name in enumerate(cols)}
    k = 250
    q, v = res.q[k], res.qd[k]
    assert [c[x][k] for x in ("x0", "y0", "z0", "qx", "qy", "qz", "qw")] == q[:7].tolist()
    assert [c[f"th{i}"][k] for i in range(1, 8)] == q[7:].tolist()
    assert [c[x][k] for x in ("vb_x", "vb_y", "vb_z", "wb_x", "wb_y", "wb_z")] == v[:6].tolist()
    # the momentum columns are SpatialRobot.momentum of the recorded state, [p; L] about the inertial origin
    np.testing.assert_array_equal([c[x][k] for x in ("px", "py", "pz", "Lx", "Ly", "Lz")], robot.momentum(q, v))
    assert c["T"][k] == robot.kinetic_energy(q, v)
    # the end effector: its position, and its velocity by central differences along the motion
    ee = [c["ee_x"][k], c["ee_y"][k], c["ee_z"][k]]
    np.testing.assert_array_equal(ee, robot.end_effector(q))
    dt = 1e-6
    fd = (robot.end_effector(robot.integrate(q, v, dt)) - robot.end_effector(robot.integrate(q, v, -dt))) / (2 * dt)
    np.testing.assert_allclose([c["ee_vx"][k], c["ee_vy"][k], c["ee_vz"][k]], fd, rtol=1e-6, atol=1e-9)
    # the readable attitude against scipy
    R0, Rk = (Rotation.from_quat(res.q[j, 3:7]).as_matrix() for j in (0, k))
    np.testing.assert_allclose([c["att_x"][k], c["att_y"][k], c["att_z"][k]],
                               Rotation.from_matrix(R0.T @ Rk).as_rotvec(), rtol=1e-9, atol=1e-15)
    assert c["att_angle"][k] == pytest.approx(np.linalg.norm(Rotation.from_matrix(R0.T @ Rk).as_rotvec()), rel=1e-9)
    for name, arr in (("th1_d", res.q_md[:, 0]), ("dth7_d", res.qd_md[:, 6]), ("u3", res.u[:, 2]), ("tau5", res.tau[:, 4]),
                      ("dhat2", res.delta_hat[:, 1])):
        np.testing.assert_array_equal(c[name], arr)


def test_the_summary_of_a_spatial_run(run):
    robot, res = run
    s = so.summarize(robot, res, settle_after=1.0)
    R = Rotation.from_quat(res.q[:, 3:7]).as_matrix()
    angles = np.linalg.norm(Rotation.from_matrix(np.einsum("ji,kjl->kil", R[0], R)).as_rotvec(), axis=1)
    assert s["base_attitude_max_deviation"] == pytest.approx(angles.max(), rel=1e-9)
    assert s["base_attitude_max_deviation"] > 1e-4  # the base turns under open-loop torques
    # the plant conserves momentum: RKMK4 at h = 0.01 keeps it to ~1e-10 of the arm's momentum
    assert len(s["momentum_max_drift"]) == 6
    assert all(r < 1e-8 for r in s["momentum_max_drift_relative"]), s["momentum_max_drift_relative"]
    # and the work of the held torques is the kinetic energy gained (to the step's truncation)
    assert s["energy_balance_max_residual_J"] < 1e-6 * (res.energy.max() + 1e-12)
    assert s["max_abs_joint_error"] == pytest.approx([1e-3] * 7, rel=1e-3)
    assert s["max_abs_joint_error_after_settle"] == pytest.approx(np.abs(res.q[res.t >= 1.0, 7:] - res.q_md[res.t >= 1.0]).max(axis=0).tolist())
    assert s["base_max_displacement_m"] == pytest.approx(np.linalg.norm(res.q[:, :3] - res.q[0, :3], axis=1).max())
    lo, hi = s["ee_speed_min_max_mm_s"]
    assert 0.0 <= lo <= hi
    # a drift that is real shows: kick the recorded momentum and the relative drift follows
    bad = SimResult(**{**res.__dict__, "momentum": res.momentum + np.r_[0, 0, 0, 0, 0, 1e-3] * (res.t[:, None] > 1)})
    p_scale, L_scale = so.arm_momentum_scale(robot, res.q, res.qd)
    assert so.summarize(robot, bad)["momentum_max_drift_relative"][1] == pytest.approx(1e-3 / L_scale, rel=1e-4)  # plus the run's own ~1e-9


def test_the_arm_momentum_scale_is_the_momentum_of_the_joint_motion_alone(run):
    robot, res = run
    k = 200
    v = np.r_[np.zeros(6), res.qd[k, 6:]]
    p, L = so.arm_momentum_scale(robot, res.q[k:k + 1], res.qd[k:k + 1])
    m = robot.momentum(res.q[k], v)
    assert (p, L) == (np.linalg.norm(m[:3]), np.linalg.norm(m[3:]))


def test_the_figures_are_written(run, tmp_path):
    robot, res = run
    paths = case_figures(robot, res, "c", tmp_path, "a spatial test")
    names = sorted(p.name for p in paths)
    assert names == ["arm3d_c.png", "base_attitude_c.png", "control_c.png", "joints_c.png", "tracking_error_c.png"]
    for p in paths:
        assert p.stat().st_size > 10_000


def test_parquet_and_mat_hold_the_csv_s_numbers_for_a_spatial_run(run, tmp_path):
    import csv

    import pyarrow.parquet as pq
    import scipy.io

    from spacerobot.study import tables

    robot, res = run
    cols, table = result_columns(res), timeseries_table(res, robot)
    tables.write_timeseries(tmp_path, "timeseries_c", cols, table, ("csv", "parquet"))
    (tmp_path / "timeseries.mat").write_bytes(tables.mat_bytes({"c": tables.struct_of(cols, table)}))
    with open(tmp_path / "timeseries_c.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == cols
    csv_data = np.array(rows[1:], float)
    par = pq.read_table(tmp_path / "timeseries_c.parquet")
    mat = scipy.io.loadmat(tmp_path / "timeseries.mat", squeeze_me=True)["c"]
    for i, name in enumerate(cols):
        assert np.array_equal(par.column(name).to_numpy(), csv_data[:, i])
        assert np.array_equal(np.atleast_1d(mat[name].item()), csv_data[:, i])


def test_the_comparison_names_spatial_model_differences():
    from spacerobot.study.compare import model_difference

    diff = {"masses[0]": 0.1, "masses[1]": 0.1, "masses[2]": 0.0, "inertias[6]": -0.05, "inertias[7]": -0.05,
            "coms[3]": None}
    assert model_difference({"model_relative_difference": diff}) == (
        "masses[0]..masses[1] +10 %, inertias[6]..inertias[7] −5 %, coms[3] differs (plant 0)")
