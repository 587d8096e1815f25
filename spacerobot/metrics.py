"""Summary numbers of one closed-loop run (the records of ``summary.json``)."""
from __future__ import annotations

import numpy as np

from . import _engine
from .dynamics import N_BASE, Robot
from .sim import SimResult

SETTLE_TIME = 20.0
"""Start of the window of ``max_abs_joint_error_after_20s`` [s]."""


def planned_ee_speed(robot: Robot, res: SimResult) -> np.ndarray:
    """End-effector speed along the plan [m/s], shape (n,).

    The joints follow ``(q_md, qd_md)`` and the base moves as momentum
    conservation dictates, ``Xd_b = -D_b^-1 D_bm qd_md`` (zero momentum); the
    base pose is the measured one.  This is the quantity of paper.md §5.4
    ("End-effector speed is 6.4-9.7 mm/s"; 8.57 mm/s at t = 0).
    """
    return _engine.planned_ee_speed(
        robot.p, np.ascontiguousarray(res.q), np.ascontiguousarray(res.q_md), np.ascontiguousarray(res.qd_md)
    )


def summarize(robot: Robot, res: SimResult) -> dict:
    """The summary record of one case.

    Returns
    -------
    dict
        JSON-ready; vectors are lists, angles in rad unless the key says
        otherwise.  See README "Outputs" for each key.
    """
    e = res.q[:, N_BASE:] - res.q_md
    after = res.t >= SETTLE_TIME
    accel = np.degrees(np.abs(res.qdd_md)).max(axis=0)
    ee = planned_ee_speed(robot, res) * 1e3
    finite = lambda a: [float(v) for v in a]  # noqa: E731
    out = {
        "status": res.status,
        "steps": int(res.steps),
        "sim_wall_s": float(res.wall_s),
        "max_abs_joint_error": finite(np.abs(e).max(axis=0)),
        "max_abs_joint_error_after_20s": finite(np.abs(e[after]).max(axis=0)) if after.any() else None,
        "base_attitude_max_deviation": float(np.abs(res.q[:, 2] - res.q[0, 2]).max()),
        "momentum_max_drift": finite(np.abs(res.momentum - res.momentum[0]).max(axis=0)),
        "energy_balance_max_residual_J": float(np.abs(res.energy - res.energy[0] - res.joint_work).max()),
        "plan_final_joints": finite(res.q_md[-1]),
        "plan_max_joint_accel_deg_s2": finite(accel),
        "ee_speed_min_max_mm_s": [float(ee.min()), float(ee.max())],
        "peak_abs_u": finite(np.abs(res.u).max(axis=0)),
        "peak_abs_tau": finite(np.abs(res.tau).max(axis=0)),
        "final_delta_hat": finite(res.delta_hat[-1]),
        "final_time_s": float(res.t[-1]),
    }
    if res.status != "ok":
        out["diverged_at_s"] = res.diverged_at
        out["diverged_values"] = res.diverged_values
    return out
