"""Summary numbers of one closed-loop run (the records of ``summary.json``)."""
from __future__ import annotations

import math
import os
import warnings

import numpy as np

from ..sim import _engine
from . import _summary
from ..model.family import family
from ..model.robot import N_BASE, Robot
from ..sim.reference import SimResult
from .schema import MetricsConfig


def _trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``integral y dt`` per column by the trapezoid rule (0 for fewer than two samples)."""
    if t.size < 2:
        return np.zeros(y.shape[1])
    return (0.5 * (y[1:] + y[:-1]) * np.diff(t)[:, None]).sum(axis=0)


def window_metrics(t: np.ndarray, e: np.ndarray, u: np.ndarray, tau: np.ndarray, settle_after: float) -> dict:
    """Tracking, control-energy and chattering metrics over ``[t_s, T]`` (theory.md §8).

    Parameters
    ----------
    t : ndarray, shape (m,), [s]
        Sample times ``t_k``; ``T = t[-1]``.
    e : ndarray, shape (m, n), [rad]
        Joint error ``q_m - q_md``.
    u, tau : ndarray, shape (m, n), [N m]
        Commands and torques held over ``[t_k, t_k + h)``.
    settle_after : float
        ``t_s`` [s].

    Returns
    -------
    dict
        ``iae_rad_s``, ``ise_rad2_s``, ``rms_error_rad`` (trapezoid rule on
        the samples in the window), ``max_abs_joint_error_after_settle``,
        ``control_energy_u_N2m2s`` and ``control_energy_tau_N2m2s``
        (``sum u_k^2 h`` over the held samples inside the window),
        ``u_sign_changes_per_s`` (count of ``u_k u_{k-1} < 0``) and
        ``u_total_variation_N_m_per_s`` (``sum |u_k - u_{k-1}|``), both per
        second of window; per joint.  Empty (``{}``) when the run ends
        before ``t_s``.

    Notes
    -----
    Known answers: ``u = A sgn(sin 2 pi f t)`` gives ``2 f`` sign changes and
    ``4 A f`` total variation per second; a constant gives 0 for both.
    """
    T = float(t[-1])
    span = T - settle_after
    if span <= 0:
        return {}
    inside = t >= _inside_from(settle_after)
    held = inside & (t < T)  # u_k acts on [t_k, t_k + h), inside [t_s, T] for k < last
    te, ee = t[inside], e[inside]
    iae, ise = _trapezoid(np.abs(ee), te), _trapezoid(ee**2, te)
    h = np.diff(t)
    dt_held = np.append(h, h[-1] if h.size else 0.0)[held]
    uh, th = u[held], tau[held]
    pairs = held[1:] & held[:-1]
    du = (u[1:] - u[:-1])[pairs]
    flips = ((u[1:] * u[:-1]) < 0)[pairs]
    return {
        "iae_rad_s": _floats(iae),
        "ise_rad2_s": _floats(ise),
        "rms_error_rad": _floats(np.sqrt(ise / span)),
        "max_abs_joint_error_after_settle": _floats(np.abs(ee).max(axis=0)),
        "control_energy_u_N2m2s": _floats((uh**2 * dt_held[:, None]).sum(axis=0)),
        "control_energy_tau_N2m2s": _floats((th**2 * dt_held[:, None]).sum(axis=0)),
        "u_sign_changes_per_s": _floats(flips.sum(axis=0) / span),
        "u_total_variation_N_m_per_s": _floats(np.abs(du).sum(axis=0) / span),
    }


WINDOW_KEYS = ("iae_rad_s", "ise_rad2_s", "rms_error_rad", "max_abs_joint_error_after_settle",
               "control_energy_u_N2m2s", "control_energy_tau_N2m2s", "u_sign_changes_per_s",
               "u_total_variation_N_m_per_s")
"""Keys of :func:`window_metrics`, in report order."""


def planned_ee_speed(robot: Robot, res: SimResult) -> np.ndarray:
    """End-effector speed along the plan [m/s], shape (n,).

    The joints follow ``(q_md, qd_md)`` and the base moves as momentum
    conservation dictates, ``Xd_b = -D_b^-1 D_bm qd_md`` (zero momentum); the
    base pose is the measured one.  This is the end-effector speed along the
    plan of theory.md §9 (6-10 mm/s in the paper case).
    """
    return _engine.planned_ee_speed(
        robot.n_joints, robot.p, np.ascontiguousarray(res.q), np.ascontiguousarray(res.q_md), np.ascontiguousarray(res.qd_md)
    )


def planned_ee_speed_range(robot: Robot, res: SimResult) -> tuple[float, float]:
    """``(min, max)`` of :func:`planned_ee_speed` [m/s], bit for bit, in one C pass without the array.

    Each row's speed is the square root of its squared speed, and the square
    root rounds monotonically, so the extremes are the roots of the extreme
    squares (one root per run instead of one per row).
    """
    return _engine.planned_ee_speed_range(
        robot.n_joints, robot.p, np.ascontiguousarray(res.q), np.ascontiguousarray(res.q_md), np.ascontiguousarray(res.qd_md)
    )


def _floats(a) -> list:
    """``a`` (a scalar or a vector) as a list of Python floats, the same numbers."""
    if type(a) is np.ndarray and a.ndim == 1 and a.dtype == np.float64:
        return a.tolist()  # float64 elements to Python floats exactly, in C
    return [float(v) for v in np.atleast_1d(a)]


def strict_json(record: dict, notes: dict) -> dict:
    """``record`` with every non-finite float replaced by ``None`` and a note saying so.

    Parameters
    ----------
    record : dict
        A summary record (nested dicts, lists, floats).
    notes : dict
        Key -> reason; a reason is added for each key that held NaN or Inf.

    Returns
    -------
    dict
        Safe for ``json.dumps(..., allow_nan=False)``.
    """
    def clean(v, key):
        if isinstance(v, float):
            if math.isfinite(v):
                return v
            notes.setdefault(key, f"not finite ({v!r}); the run produced non-finite numbers")
            return None
        if isinstance(v, dict):
            return {k: clean(x, k if key is None else key) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            if _finite_floats(v):  # the common case: finite numbers, kept
                return list(v)
            return [clean(x, key) for x in v]
        return v

    out = {}
    for k, v in record.items():  # the common cases inline: a finite float, a list of them
        t = type(v)
        if t is float and math.isfinite(v):
            out[k] = v
        elif t is list and _finite_floats(v):
            out[k] = list(v)
        else:
            out[k] = clean(v, k)
    return out


def _finite_floats(v) -> bool:
    """Every element of the sequence ``v`` is a finite ``float`` (``True`` for an empty one)."""
    return all(map(float.__instancecheck__, v)) and all(map(math.isfinite, v))


def saturation_fraction(u: np.ndarray, u_max) -> list:
    """Fraction of the samples at the actuator bound, per joint (docs/theory.md eq. (60)).

    Parameters
    ----------
    u : ndarray, shape (m, n), [N m]
        The commands after saturation (``|u_k,i| <= u_max,i``).
    u_max : sequence of n float, [N m]
        The bound; ``inf`` for none (fraction 0).

    Returns
    -------
    list of n float
        ``#{k : |u_k,i| >= u_max,i} / m``; 0 when ``m = 0``.
    """
    u = np.asarray(u, float)
    if u.shape[0] == 0:
        return [0.0] * u.shape[1]
    return _floats((np.abs(u) >= np.asarray(u_max, float)).mean(axis=0))


def _inside_from(settle_after: float) -> float:
    """First time of the window [s]: ``t_s`` less a relative 1e-9, so that the sample at ``t_s`` is inside."""
    return settle_after - 1e-9 * max(1.0, abs(settle_after))


def _compiled_reductions(robot, res: SimResult, settle_after: float, u_max) -> dict | None:
    """``spacerobot.study._summary.reductions`` of a planar run, or ``None`` when it does not cover it.

    It covers a :class:`~spacerobot.model.robot.Robot` (planar chain, any n)
    whose recorded rows are all finite; anything else (a spatial robot, a row
    with NaN or Inf) is left to the NumPy expressions of :func:`summarize`.
    """
    if not isinstance(robot, Robot) or res.q.ndim != 2 or res.q.shape[1] != N_BASE + res.q_md.shape[1]:
        return None
    n = res.q_md.shape[1]
    T = float(res.t[-1])
    span = T - settle_after
    bound = np.full(n, np.inf) if u_max is None else np.asarray(u_max, float)
    try:
        c = np.ascontiguousarray  # the engine's rows already are; the reference loop's q is a view of [q, qd]
        red = _summary.reductions(res.t, c(res.q), c(res.q_md), c(res.qdd_md), c(res.u), c(res.tau), res.momentum,
                                  res.energy, res.joint_work, bound, _inside_from(settle_after), int(span > 0))
    except (ValueError, TypeError):  # shapes or dtypes it does not take
        return None
    if red is not None:
        red["span"] = span
    return red


def _window_from(red: dict, t: np.ndarray, settle_after: float) -> dict:
    """:func:`window_metrics` from the compiled sums (the same final expressions)."""
    span = red["span"]
    if span <= 0:
        return {}
    ise = red["ise"]
    return {
        "iae_rad_s": _floats(red["iae"]),
        "ise_rad2_s": _floats(ise),
        "rms_error_rad": _floats(np.sqrt(ise / span)),
        "max_abs_joint_error_after_settle": _floats(red["max_abs_e_inside"]),
        "control_energy_u_N2m2s": _floats(red["energy_u"]),
        "control_energy_tau_N2m2s": _floats(red["energy_tau"]),
        "u_sign_changes_per_s": _floats(red["flips"] / span),
        "u_total_variation_N_m_per_s": _floats(red["variation"] / span),
    }


def summarize(robot: Robot, res: SimResult, settle_after: float = MetricsConfig.settle_after, u_max=None,
              compiled: bool | None = None) -> dict:
    """The summary record of one case.

    Parameters
    ----------
    robot : Robot
        The plant.
    res : SimResult
    settle_after : float
        Start of the settling window of the window metrics [s] (``[metrics] settle_after``).
    u_max : sequence of n float, optional
        The actuator bound [N m] (``[actuator] u_max``; default none) for
        ``saturation_fraction``, the fraction of samples at it per joint.

    Returns
    -------
    dict
        Strict-JSON ready (no NaN or Inf): vectors are lists, angles in rad
        unless the key says otherwise.  A metric that cannot be computed is
        ``None`` and ``notes[key]`` says why.  See docs/guide/outputs.md.

    Other Parameters
    ----------------
    compiled : bool, optional
        The maxima, sums and counts over the rows in one C pass
        (``spacerobot.study._summary``, no NumPy temporaries) when
        ``None`` (default) and it covers the run (a planar robot, finite
        rows), else the NumPy expressions; ``False`` always the NumPy
        expressions; ``True`` the C pass or ``ValueError``.  Both give the
        same numbers bit for bit (tests/test_summary_c.py).
    """
    notes: dict[str, str] = {}
    rows = res.t.size
    red = None
    out = {"status": res.status, "steps": int(res.steps) if rows else 0, "sim_wall_s": float(res.wall_s),
           "settle_after_s": float(settle_after)}
    if rows == 0:
        no_rows(out, notes, res, ("max_abs_joint_error", *WINDOW_KEYS, *CHATTER_KEYS,
                                  "base_attitude_max_deviation", "momentum_max_drift", *JOINT_CHANNEL_KEYS))
    else:
        red = _compiled_reductions(robot, res, settle_after, u_max) if compiled is not False else None
        if compiled and red is None:
            raise ValueError("summarize: the compiled reductions do not cover this run (a spatial robot or a "
                             "non-finite value)")
        e = None if red is not None else res.q[:, N_BASE:] - res.q_md
        if red is not None:  # the same numbers as the NumPy expressions below, bit for bit
            m = res.t.size
            # the loop's range when it kept one for these rows (the same numbers), else the pass over the rows;
            # x 1e3 rounds monotonically too: min(1e3 v) = 1e3 min(v)
            loop = res.loop_ee_speed_range()
            lo, hi = loop if loop is not None else planned_ee_speed_range(robot, res)
            out.update({
                "max_abs_joint_error": _floats(red["max_abs_e"]),
                "base_attitude_max_deviation": float(red["attitude"]),
                "momentum_max_drift": _floats(red["momentum_drift"]),
                "energy_balance_max_residual_J": float(red["energy_residual"]),
                "plan_final_joints": _floats(res.q_md[-1]),
                "plan_max_joint_accel_deg_s2": _floats(np.degrees(red["max_abs_qdd"])),
                "ee_speed_min_max_mm_s": [lo * 1e3, hi * 1e3],
                "peak_abs_u": _floats(red["peak_u"]),
                "peak_abs_tau": _floats(red["peak_tau"]),
                "saturation_fraction": _floats(red["saturated"] / m),
                "final_delta_hat": _floats(res.delta_hat[-1]),
                "final_time_s": float(res.t[-1]),
            })
        else:
            out.update({
                "max_abs_joint_error": _floats(np.abs(e).max(axis=0)),
                "base_attitude_max_deviation": float(np.abs(res.q[:, 2] - res.q[0, 2]).max()),
                "momentum_max_drift": _floats(np.abs(res.momentum - res.momentum[0]).max(axis=0)),
            })
            out.update(joint_channels(res, planned_ee_speed(robot, res) * 1e3, u_max))
        window = _window_from(red, res.t, settle_after) if red is not None else window_metrics(
            res.t, e, res.u, res.tau, settle_after)
        window_into(out, notes, window, res.t[-1], settle_after)
        chatter_into(out, notes, res, settle_after)
    out = finish(out, notes, res)
    if red is not None and rows and os.environ.get(CHECK_ENV):  # the test suite's cross-check of the two paths
        _check_agree(out, summarize(robot, res, settle_after, u_max, compiled=False))
    return out


SUMMARY_KEYS = ("base_attitude_max_deviation", "control_energy_tau_N2m2s", "control_energy_u_N2m2s", "controller_type",
                "ee_speed_min_max_mm_s", "energy_balance_max_residual_J", "final_delta_hat", "final_time_s",
                "iae_rad_s", "ise_rad2_s", "max_abs_joint_error", "max_abs_joint_error_after_settle",
                "model_matches_plant", "model_relative_difference", "momentum_max_drift", "peak_abs_tau",
                "peak_abs_u", "plan_final_joints", "plan_max_joint_accel_deg_s2", "planner_attitude_row",
                "planner_mode", "rms_error_rad", "saturation_fraction", "settle_after_s", "sim_wall_s", "status",
                "steps", "u_sign_changes_per_s", "u_total_variation_N_m_per_s")
"""The keys every case's summary holds, whatever its robot, planner and status (a metric that cannot be
computed is ``None``, not absent)."""
SPATIAL_SUMMARY_KEYS = ("base_attitude_final_rotvec", "momentum_max_drift_relative")
"""The keys a spatial robot's summary holds besides :data:`SUMMARY_KEYS`."""
CAPTURE_SUMMARY_KEYS = ("capture_time_s", "capture_position_error_m", "capture_relative_speed_m_s",
                        "capture_within_tolerance")
"""The keys a capture case's summary holds besides :data:`SUMMARY_KEYS`."""


def summary_keys(case) -> frozenset:
    """The keys that the summary of ``case`` (a :class:`~spacerobot.study.schema.CaseConfig`) always holds.

    A ``diverged`` summary holds ``diverged_at_s`` and ``diverged_values``
    too; a sweep's ``--resume`` checks the others of each kept record.
    """
    from .spatial_chain import SpatialChain

    keys = set(SUMMARY_KEYS)
    if isinstance(case.robot, SpatialChain):
        keys.update(SPATIAL_SUMMARY_KEYS)
    if case.planner.mode == "capture":
        keys.update(CAPTURE_SUMMARY_KEYS)
    return frozenset(keys)


JOINT_CHANNEL_KEYS = ("energy_balance_max_residual_J", "plan_final_joints", "plan_max_joint_accel_deg_s2",
                      "ee_speed_min_max_mm_s", "peak_abs_u", "peak_abs_tau", "saturation_fraction",
                      "final_delta_hat", "final_time_s")
"""The summary keys that depend on the joints and the plan only: the same for planar and spatial robots."""


def no_rows(out: dict, notes: dict, res: SimResult, keys) -> None:
    """``out[key] = None`` for each of ``keys``, with the note saying why a run recorded no row."""
    for key in keys:
        out[key] = None
        notes[key] = ("no step was recorded: the controller failed at the first step"
                      if res.status == "controller_error" else
                      "no step was recorded: the initial state already held a bad value")


def joint_channels(res: SimResult, ee: np.ndarray, u_max=None) -> dict:
    """The :data:`JOINT_CHANNEL_KEYS` entries of a summary, by the NumPy expressions.

    Parameters
    ----------
    res : SimResult
        A run with at least one row (planar or spatial).
    ee : ndarray, shape (rows,), [mm/s]
        The planned end-effector speed.
    u_max : sequence of n float, optional, [N m]
    """
    return {
        "energy_balance_max_residual_J": float(np.abs(res.energy - res.energy[0] - res.joint_work).max()),
        "plan_final_joints": _floats(res.q_md[-1]),
        "plan_max_joint_accel_deg_s2": _floats(np.degrees(np.abs(res.qdd_md)).max(axis=0)),
        "ee_speed_min_max_mm_s": [float(ee.min()), float(ee.max())],
        "peak_abs_u": _floats(np.abs(res.u).max(axis=0)),
        "peak_abs_tau": _floats(np.abs(res.tau).max(axis=0)),
        "saturation_fraction": saturation_fraction(res.u, [np.inf] * res.u.shape[1] if u_max is None else u_max),
        "final_delta_hat": _floats(res.delta_hat[-1]),
        "final_time_s": float(res.t[-1]),
    }


def window_into(out: dict, notes: dict, window: dict, t_end: float, settle_after: float) -> None:
    """The :data:`WINDOW_KEYS` of ``window`` into ``out`` (``None`` plus a note in ``notes`` when missing)."""
    for key in WINDOW_KEYS:
        out[key] = window.get(key)
        if key not in window:
            notes[key] = f"the run ends at {t_end:.6g} s, not after metrics.settle_after = {settle_after:g} s"


CHATTER_KEYS = ("rate_chatter_ratio", "u_step_rms_N_m")
"""Per joint, over the window [``settle_after``, T], theory.md eq. (61b): the RMS of the joint rate's change from
one step to the next over the largest planned rate, and the RMS of the command's step-to-step change [N m]."""


def chatter_into(out: dict, notes: dict, res: SimResult, settle_after: float) -> None:
    """The :data:`CHATTER_KEYS` of a run's rows into ``out`` (``None`` plus a note when the window holds fewer
    than two rows, and per joint ``None`` for a joint whose plan does not move in the window)."""
    n = res.q_md.shape[1]
    inside = res.t >= settle_after - 1e-9 * max(1.0, abs(settle_after))
    if np.count_nonzero(inside) < 2:
        for key in CHATTER_KEYS:
            out[key] = None
            notes[key] = f"the run ends at {res.t[-1]:.6g} s, not after metrics.settle_after = {settle_after:g} s"
        return
    rate_step = np.sqrt(np.mean(np.diff(res.qd[inside, -n:], axis=0) ** 2, axis=0))
    plan_rate = np.abs(res.qd_md[inside]).max(axis=0)
    out["rate_chatter_ratio"] = [float(r / p) if p > 0 else None for r, p in zip(rate_step.tolist(), plan_rate.tolist())]
    if not all(p > 0 for p in plan_rate.tolist()):
        notes["rate_chatter_ratio"] = "null for a joint whose planned rate is zero over the window"
    out["u_step_rms_N_m"] = _floats(np.sqrt(np.mean(np.diff(res.u[inside], axis=0) ** 2, axis=0)))


def finish(out: dict, notes: dict, res: SimResult) -> dict:
    """``out`` with the status's own fields, made strict JSON, with ``notes`` (if any) under ``"notes"``."""
    if res.status == "limit":  # a joint left its angle or rate limits, docs/theory.md eqs. (56)-(57)
        out["limit_at_s"] = res.limit_at
        out["limit_values"] = res.limit_values
        out["status_message"] = f"left a joint limit: {res.limit_message}"  # one line naming joint and time
    elif res.status == "diverged":
        out["diverged_at_s"] = res.diverged_at
        out["diverged_values"] = res.diverged_values
    if res.status == "controller_error":  # the class, method, time and what was wrong
        out["status_message"] = f"stopped on a {res.message}"
    out = strict_json(out, notes)
    if notes:
        out["notes"] = notes
    return out


CHECK_ENV = "SPACEROBOT_CHECK_SUMMARY"
"""When set (tests/conftest.py sets it for the whole suite, subprocesses included), every summary
taken by the compiled reductions is taken again by the NumPy expressions and must agree to 1e-12."""


def _check_agree(fast: dict, ref: dict, rtol: float = 1e-12) -> None:
    """Raise ``AssertionError`` naming the first key where the two summaries differ by more than ``rtol``."""
    def same(a, b):
        if isinstance(a, dict) and isinstance(b, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        if isinstance(a, list) and isinstance(b, list):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
        if isinstance(a, float) and isinstance(b, float):
            return a == b or abs(a - b) <= rtol * max(abs(a), abs(b))
        return a == b

    for key in fast.keys() | ref.keys():
        if key != "sim_wall_s" and not same(fast.get(key), ref.get(key)):
            raise AssertionError(f"summarize: the compiled reductions give {key} = {fast.get(key)!r}, "
                                 f"the NumPy expressions {ref.get(key)!r}")


def end_effector_motion(robot: Robot, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Actual end-effector position and velocity of recorded states.

    Parameters
    ----------
    robot : Robot or SpatialRobot
    q, qd : ndarray, shape (m, 3 + n), or (m, 7 + n) and (m, 6 + n)

    Returns
    -------
    r_E : ndarray, shape (m, 2) or (m, 3), [m]
    v_E : ndarray, shape (m, 2) or (m, 3), [m/s]
        ``J(q) qd`` (the full Jacobian: the base moves too).
    """
    m, nq = q.shape
    if family(robot).spatial:  # J (6, 6 + n) in the inertial frame, linear rows first (theory.md §10.11)
        X, J = np.empty(12), np.empty(6 * qd.shape[1])
        pos, vel = np.empty((m, 3)), np.empty((m, 3))
        for k in range(m):
            robot.kernels.end_effector(np.ascontiguousarray(q[k]), robot.p, X, J)
            pos[k], vel[k] = X[:3], J.reshape(6, -1)[:3] @ qd[k]
        return pos, vel
    r, J = np.empty(2), np.empty(2 * nq)
    pos, vel = np.empty((m, 2)), np.empty((m, 2))
    for k in range(m):
        robot.kernels.end_effector(np.ascontiguousarray(q[k]), robot.p, r, J)
        pos[k] = r
        vel[k] = J.reshape(2, nq) @ qd[k]
    return pos, vel


DEFAULT_POSITION_TOLERANCE_M = 1e-3
"""Capture succeeds within this distance of the grasp point at T_c [m] (``[target] position_tolerance``)."""
DEFAULT_SPEED_TOLERANCE_M_S = 0.02
"""... and this relative speed [m/s]: the paper's requirement Delta v < 0.02 m/s (theory.md §9)."""


def capture_summary(robot: Robot, planner, res: SimResult, warn: bool = True,
                    position_tolerance: float = DEFAULT_POSITION_TOLERANCE_M,
                    speed_tolerance: float = DEFAULT_SPEED_TOLERANCE_M_S) -> dict:
    """The capture metrics of a run of :class:`~spacerobot.plan.capture.CapturePlanner` (theory.md §5, §8).

    Parameters
    ----------
    robot : Robot
    planner : CapturePlanner
    res : SimResult
    warn : bool
        Warn (``UserWarning``) when the planner used damped least squares.
    position_tolerance : float, [m]
    speed_tolerance : float, [m/s]
        The capture succeeds when, at ``capture_time``, the plant's end
        effector is within ``position_tolerance`` of the grasp point and its
        velocity within ``speed_tolerance`` of the grasp point's.

    Returns
    -------
    dict
        ``capture_time_s``; ``capture_position_error_m`` and
        ``capture_relative_speed_m_s`` (actual end effector against the grasp
        point ``p_g`` at the recorded step nearest ``capture_time``);
        ``capture_position_tolerance_m``, ``capture_speed_tolerance_m_s``,
        ``capture_within_tolerance`` (``None`` when the run ended before
        ``capture_time``), ``capture_missed_by_m`` and
        ``capture_missed_by_m_s`` (how far each error is above its
        tolerance, 0 when within);
        ``post_capture_max_position_error_m`` and
        ``post_capture_max_relative_speed_m_s`` (over ``t >= capture_time``);
        ``plan_sigma_min`` (smallest row-normalised singular value of
        ``[g; J*]`` along the plan), ``plan_damped_steps``, ``plan_max_damping_m``;
        ``peak_abs_joint_rate`` and ``peak_abs_plan_joint_rate`` [rad/s].
        Strict-JSON ready; a value that cannot be computed is ``None`` with a
        reason in ``notes``.
    """
    notes: dict[str, str] = {}
    tgt = planner.target
    out: dict = {"capture_time_s": float(tgt.capture_time), "capture_position_tolerance_m": float(position_tolerance),
                 "capture_speed_tolerance_m_s": float(speed_tolerance)}
    keys = ("capture_position_error_m", "capture_relative_speed_m_s", "post_capture_max_position_error_m",
            "post_capture_max_relative_speed_m_s", "capture_within_tolerance", "capture_missed_by_m",
            "capture_missed_by_m_s", "plan_sigma_min", "plan_damped_steps", "plan_max_damping_m",
            "peak_abs_joint_rate", "peak_abs_plan_joint_rate")
    if res.t.size == 0:
        for key in keys:
            out[key] = None
            notes[key] = "no step was recorded"
        out["notes"] = notes
        return out
    ee, vee = end_effector_motion(robot, res.q, res.qd)
    pg, vg, _ = tgt.grasp(res.t)
    dist = np.linalg.norm(ee - pg, axis=1)
    speed = np.linalg.norm(vee - vg, axis=1)
    h = res.t[1] - res.t[0] if res.t.size > 1 else 0.0
    kc = int(round(tgt.capture_time / h)) if h > 0 else 0
    if kc < res.t.size:
        after = res.t >= res.t[kc]
        # a non-finite error is a miss (never success): NaN fails both comparisons
        within = bool(dist[kc] <= position_tolerance and speed[kc] <= speed_tolerance)
        out.update({
            "capture_position_error_m": float(dist[kc]),
            "capture_relative_speed_m_s": float(speed[kc]),
            "post_capture_max_position_error_m": float(dist[after].max()),
            "post_capture_max_relative_speed_m_s": float(speed[after].max()),
            "capture_within_tolerance": within,
            "capture_missed_by_m": float(max(dist[kc] - position_tolerance, 0.0)),
            "capture_missed_by_m_s": float(max(speed[kc] - speed_tolerance, 0.0)),
        })
    else:
        for key in keys[:7]:
            out[key] = None
            notes[key] = f"the run ends at {res.t[-1]:.6g} s, before capture_time = {tgt.capture_time:g} s"
    sig = res.sigma_min if res.sigma_min is not None else np.full(res.t.size, np.nan)
    lam = res.damping if res.damping is not None else np.zeros(res.t.size)
    damped = int(np.count_nonzero(lam > 0))
    out.update({
        "plan_sigma_min": float(np.nanmin(sig)) if np.isfinite(sig).any() else None,
        "plan_damped_steps": damped,
        "plan_max_damping_m": float(np.nanmax(lam)) if np.isfinite(lam).any() else None,
        "peak_abs_joint_rate": _floats(np.abs(res.qd[:, family(robot).base_v:]).max(axis=0)),
        "peak_abs_plan_joint_rate": _floats(np.abs(res.qd_md).max(axis=0)),
    })
    if damped and warn:
        warnings.warn(
            f"the capture planner used damped least squares on {damped} of {res.t.size} steps "
            f"(sigma_min of the row-normalised [g; J*] reached {np.nanmin(sig):.3g} < damping_threshold = "
            f"{planner.damping_threshold:g}; lambda up to {np.nanmax(lam):.3g} m): the end effector lags the "
            "closing path there",
            stacklevel=2,
        )
    out = strict_json(out, notes)
    if notes:
        out["notes"] = notes
    return out


def capture_miss(summary: dict) -> str | None:
    """One line saying how a capture missed its tolerances, or ``None`` when it did not miss.

    Parameters
    ----------
    summary : dict
        A record with the keys of :func:`capture_summary`.  A run that ended
        before ``capture_time`` is not judged here (``capture_within_tolerance``
        is ``None``; its status says why it ended).
    """
    if summary.get("capture_within_tolerance") is not False:
        return None
    err, speed = summary.get("capture_position_error_m"), summary.get("capture_relative_speed_m_s")
    tol_p, tol_v = summary["capture_position_tolerance_m"], summary["capture_speed_tolerance_m_s"]

    def part(value, tol, unit, key, what):
        shown = "not finite" if value is None else f"{value:.4g} {unit}"
        over = value is None or value > tol
        return f"{what} {shown} ({'above' if over else 'within'} target.{key} = {tol:g} {unit})"

    return (f"missed the capture at t = {summary['capture_time_s']:g} s: "
            + part(err, tol_p, "m", "position_tolerance", "end effector to grasp point")
            + ", " + part(speed, tol_v, "m/s", "speed_tolerance", "relative speed"))
