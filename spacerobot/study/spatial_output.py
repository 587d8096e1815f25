"""Time series and summary numbers of a spatial run (docs/theory.md §10).

A spatial :class:`~spacerobot.sim.reference.SimResult` holds ``q = [r0 (3),
quat (x, y, z, w), th]`` (n + 7 columns), ``qd = [v_b, w_b (base frame), dth]``
(n + 6) and the momentum ``[p (3), L (3)]`` about the inertial origin in the
inertial frame.  The base attitude is read through ``R0(0)^T R0(t)``, the
rotation from the initial base frame to the current one:

- its rotation vector (:func:`attitude_rotvec`, the readable attitude columns
  ``att_x, att_y, att_z`` [rad], in the initial base frame);
- its angle in [0, pi] (:func:`~spacerobot.model.family.attitude_angle`, column ``att_angle`` and the
  summary's ``base_attitude_max_deviation``).
"""
from __future__ import annotations

import numpy as np

from ..model.family import attitude_angle, relative_quaternions  # noqa: F401  (re-exported: this module's API)
from .metrics import (CHATTER_KEYS, JOINT_CHANNEL_KEYS, WINDOW_KEYS, _floats, chatter_into, finish, joint_channels,
                      no_rows, window_into,
                      window_metrics)
from .schema import MetricsConfig

BASE_Q, BASE_V = 7, 6
"""Base entries of a spatial q and qd."""
SPATIAL_EE_COLUMNS = ["ee_x", "ee_y", "ee_z", "ee_vx", "ee_vy", "ee_vz"]
"""The end-effector frame origin [m] and its velocity ``J v`` [m/s], inertial frame."""


def is_spatial_result(res) -> bool:
    """The result is a spatial run: q holds a quaternion, one column more than qd (n + 7 against n + 6)."""
    return res.q.ndim == 2 and res.q.shape[1] == res.qd.shape[1] + 1


def base_offsets(res) -> tuple[int, int]:
    """``(base_q, base_v)``: the joints are ``q[:, base_q:]`` and ``qd[:, base_v:]`` (3, 3 planar; 7, 6 spatial)."""
    return (BASE_Q, BASE_V) if is_spatial_result(res) else (3, 3)


def attitude_rotvec(quat: np.ndarray) -> np.ndarray:
    """Rotation vector of ``R0(0)^T R0(t)`` per row [rad], shape (m, 3), in the initial base frame.

    Its norm is :func:`~spacerobot.model.family.attitude_angle`; its direction the axis.
    """
    d = relative_quaternions(quat)
    s = np.linalg.norm(d[:, :3], axis=1)
    angle = 2.0 * np.arctan2(s, d[:, 3])
    # angle / s -> 2 / w as s -> 0 (the series of 2 atan2(s, w) / s)
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0 / np.maximum(d[:, 3], 1e-300))
    return d[:, :3] * scale[:, None]


def spatial_attitude(res) -> np.ndarray:
    """The angle of ``R0(0)^T R0(t)`` per row of a spatial run [rad]: the loop's own (``res.attitude``, the
    engine's base-kind hook) when it recorded one, else :func:`~spacerobot.model.family.attitude_angle` of the recorded quaternions."""
    return res.attitude if res.attitude is not None else attitude_angle(res.q[:, 3:7])


def attitude_deviation(res) -> np.ndarray:
    """The base attitude deviation per row [rad]: ``th0 - th0(0)`` (planar, signed) or the angle of ``R0(0)^T R0(t)`` (spatial)."""
    if res.t.size == 0:
        return np.zeros(0)
    if is_spatial_result(res):
        return spatial_attitude(res)
    return res.q[:, 2] - res.q[0, 2]


SPATIAL_CAPTURE_COLUMNS = ["grasp_x", "grasp_y", "grasp_z", "pd_x", "pd_y", "pd_z", "sigma_min", "damping"]
"""Extra columns of a spatial capture case: the grasp point p_g, the closing path p_d [m], the planner's diagnostics."""


def timeseries_columns(n: int, parts: bool = False, measured: bool = False, capture: bool = False) -> list[str]:
    """Columns of a spatial run's ``timeseries_<case>.csv``.

    ``t``; the base position ``x0 y0 z0`` [m] and quaternion ``qx qy qz qw``;
    the readable attitude ``att_x att_y att_z`` (rotation vector of
    ``R0(0)^T R0(t)``) and ``att_angle`` [rad]; the joints ``th1..thn``; the
    base velocities ``vb_x vb_y vb_z`` [m/s] and ``wb_x wb_y wb_z`` [rad/s]
    (base frame); ``dth1..dthn``; the plan ``th_d, dth_d, ddth_d``; ``u``,
    ``tau``, ``dhat``; the momentum ``px py pz`` [N s] and ``Lx Ly Lz``
    [N m s] (about the inertial origin, inertial frame); the kinetic energy
    ``T``; the end effector :data:`SPATIAL_EE_COLUMNS`; then, as for planar
    runs, the measured joints with sensor noise and the law's parts.
    """
    j = range(1, n + 1)
    cols = (
        ["t", "x0", "y0", "z0", "qx", "qy", "qz", "qw", "att_x", "att_y", "att_z", "att_angle"]
        + [f"th{i}" for i in j]
        + ["vb_x", "vb_y", "vb_z", "wb_x", "wb_y", "wb_z"] + [f"dth{i}" for i in j]
        + [f"th{i}_d" for i in j] + [f"dth{i}_d" for i in j] + [f"ddth{i}_d" for i in j]
        + [f"u{i}" for i in j] + [f"tau{i}" for i in j] + [f"dhat{i}" for i in j]
        + ["px", "py", "pz", "Lx", "Ly", "Lz", "T"] + SPATIAL_EE_COLUMNS
    )
    if measured:
        cols += [f"th{i}_meas" for i in j] + [f"dth{i}_meas" for i in j]
    if parts:
        cols += [f"{name}{i}" for name in ("u_eq", "u_sw", "s", "sigma") for i in j]
    return cols + (SPATIAL_CAPTURE_COLUMNS if capture else [])


def end_effector_motion(robot, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position and linear velocity of recorded spatial states.

    Parameters
    ----------
    robot : SpatialRobot
    q : ndarray, shape (m, n + 7)
    v : ndarray, shape (m, n + 6)

    Returns
    -------
    r_E : ndarray, shape (m, 3), [m]
    v_E : ndarray, shape (m, 3), [m/s]
        Rows 0..2 of ``J(q) v`` (inertial frame; the base moves too).
    """
    m, nv = q.shape[0], robot.nv
    X, J = np.empty(12), np.empty(6 * nv)
    pos, vel = np.empty((m, 3)), np.empty((m, 3))
    for k in range(m):
        robot.kernels.end_effector(np.ascontiguousarray(q[k]), robot.p, X, J)
        pos[k] = X[:3]
        vel[k] = J.reshape(6, nv)[:3] @ v[k]
    return pos, vel


def timeseries_table(res, robot, parts: bool, planner=None) -> np.ndarray:
    """Rows of a spatial run's time series in :func:`timeseries_columns` order.

    Parameters
    ----------
    res : SimResult
        A spatial run.
    robot : SpatialRobot
        The plant.
    parts : bool
        Append the law's ``u_eq, u_sw, s, sigma``.
    planner : SpatialCapturePlanner, optional
        With one, the :data:`SPATIAL_CAPTURE_COLUMNS` are appended.
    """
    ee, vee = end_effector_motion(robot, res.q, res.qd)
    quat = res.q[:, 3:7]
    cols = [res.t, res.q[:, :7], attitude_rotvec(quat), spatial_attitude(res), res.q[:, BASE_Q:], res.qd,
            res.q_md, res.qd_md, res.qdd_md, res.u, res.tau, res.delta_hat, res.momentum, res.energy, ee, vee]
    if res.q_meas is not None:
        cols += [res.q_meas, res.qd_meas]
    if parts:
        cols += [res.parts[:, i, :] for i in range(4)]
    if planner is not None:
        nan = np.full(res.t.size, np.nan)
        cols += [planner.target.grasp(res.t)[0], planner.target.desired(res.t, planner.d0)[0],
                 nan if res.sigma_min is None else res.sigma_min, nan if res.damping is None else res.damping]
    return np.column_stack(cols)


def arm_momentum_scale(robot, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """The momentum scale of the joints' motion: ``max_t |p|`` and ``max_t |L|`` with the base velocity zeroed.

    The momentum the arm's motion would carry if the base did not react
    (``SpatialRobot.momentum(q, [0_6, dth])``); the drift of the total
    momentum is reported relative to it (:func:`summarize`).

    Returns
    -------
    (p_scale [N s], L_scale [N m s]) : tuple of float
    """
    out = np.empty(7)
    w = np.zeros(robot.nv)
    p, L = 0.0, 0.0
    for k in range(q.shape[0]):
        w[BASE_V:] = v[k, BASE_V:]
        robot.kernels.momentum_energy(np.ascontiguousarray(q[k]), w, robot.p, out)
        p, L = max(p, float(np.linalg.norm(out[:3]))), max(L, float(np.linalg.norm(out[3:6])))
    return p, L


def planned_ee_speed(robot, q: np.ndarray, q_md: np.ndarray, qd_md: np.ndarray) -> np.ndarray:
    """End-effector speed along the plan [m/s], shape (m,).

    The joints follow ``(q_md, qd_md)`` and the base moves by the
    zero-momentum relation ``[v_b; w_b] = -G qd_md``, ``G = D_b^-1 D_bm``
    (theory.md eq. (65)); the base pose is the measured one (as the planar
    :func:`spacerobot.study.metrics.planned_ee_speed`).
    """
    m, nv = q.shape[0], robot.nv
    D, X, J = np.empty(nv * nv), np.empty(12), np.empty(6 * nv)
    out = np.empty(m)
    x = np.empty(robot.nq)
    v = np.empty(nv)
    for k in range(m):
        x[:BASE_Q], x[BASE_Q:] = q[k, :BASE_Q], q_md[k]
        robot.kernels.mass_matrix(x, robot.p, D)
        Dm = D.reshape(nv, nv)
        v[:BASE_V] = -np.linalg.solve(Dm[:BASE_V, :BASE_V], Dm[:BASE_V, BASE_V:] @ qd_md[k])
        v[BASE_V:] = qd_md[k]
        robot.kernels.end_effector(x, robot.p, X, J)
        out[k] = np.linalg.norm(J.reshape(6, nv)[:3] @ v)
    return out


def summarize(robot, res, settle_after: float = MetricsConfig.settle_after, u_max=None) -> dict:
    """The summary record of a spatial case (the keys of :func:`spacerobot.study.metrics.summarize`).

    Differences from the planar record: ``base_attitude_max_deviation`` is
    the largest angle of ``R0(0)^T R0(t)`` [rad] (``res.attitude``, as the
    loop evaluated it); ``momentum_max_drift`` has
    six entries ``[p (3) N s, L (3) N m s]`` (``max_t |M_i(t) - M_i(0)|``);
    ``momentum_max_drift_relative`` is ``[max_t |p(t) - p(0)| / p_scale,
    max_t |L(t) - L(0)| / L_scale]`` with the scales of
    :func:`arm_momentum_scale` (``None`` when the arm does not move);
    ``base_max_displacement_m`` is ``max_t |r0(t) - r0(0)|``.

    Parameters
    ----------
    robot : SpatialRobot
        The plant.
    res : SimResult
        A spatial run.
    settle_after : float, [s]
    u_max : sequence of n float, optional, [N m]
    """
    notes: dict[str, str] = {}
    rows = res.t.size
    out = {"status": res.status, "steps": int(res.steps) if rows else 0, "sim_wall_s": float(res.wall_s),
           "settle_after_s": float(settle_after)}
    keys = ("max_abs_joint_error", *WINDOW_KEYS, *CHATTER_KEYS, "base_attitude_max_deviation",
            "base_attitude_final_rotvec", "base_max_displacement_m", "momentum_max_drift",
            "momentum_max_drift_relative", *JOINT_CHANNEL_KEYS)
    if rows == 0:
        no_rows(out, notes, res, keys)
    else:
        e = res.q[:, BASE_Q:] - res.q_md
        drift = np.abs(res.momentum - res.momentum[0])
        p_scale, L_scale = arm_momentum_scale(robot, res.q, res.qd)
        dp = float(np.linalg.norm(res.momentum[:, :3] - res.momentum[0, :3], axis=1).max())
        dL = float(np.linalg.norm(res.momentum[:, 3:] - res.momentum[0, 3:], axis=1).max())
        rel = [dp / p_scale if p_scale > 0 else None, dL / L_scale if L_scale > 0 else None]
        ee = planned_ee_speed(robot, res.q, res.q_md, res.qd_md) * 1e3
        out.update({
            "max_abs_joint_error": _floats(np.abs(e).max(axis=0)),
            # the angle as the loop evaluated it (the engine's attitude_deviation hook); the final rotation
            # vector from the first and last quaternions only
            "base_attitude_max_deviation": float(spatial_attitude(res).max()),
            "base_attitude_final_rotvec": _floats(attitude_rotvec(res.q[[0, -1], 3:7])[-1]),
            "base_max_displacement_m": float(np.linalg.norm(res.q[:, :3] - res.q[0, :3], axis=1).max()),
            "momentum_max_drift": _floats(drift.max(axis=0)),
            "momentum_max_drift_relative": rel,
        })
        out.update(joint_channels(res, ee, u_max))
        if None in rel:
            notes["momentum_max_drift_relative"] = "the joints do not move, so there is no arm momentum to compare with"
        window_into(out, notes, window_metrics(res.t, e, res.u, res.tau, settle_after), res.t[-1], settle_after)
        chatter_into(out, notes, res, settle_after)
    return finish(out, notes, res)
