"""Closed-loop simulation: planner, ZOH controller, dead zone and the RK4 plant.

Per step ``k`` (theory.md §1)::

    ref_k            = planner.reference(t_k, z_p,k)
    u_k, z_c,k+1     = controller(t_k, q_k, qd_k, ref_k, z_c,k, h)      (zero-order hold)
    tau_k            = DZ(u_k)                                          eq. (2)
    x_k+1            = RK4(x' = [qd; D^-1([0; tau_k] - h)], x_k, h)     eq. (5)
    z_p,k+1          = RK4(z_p' = planner.derivative, z_p,k, h)

A spatial robot (:class:`~spacerobot.model.spatial_robot.SpatialRobot`, theory.md
§10.8) is run by the same loop: ``q = [r0, quat (x, y, z, w), th]`` and
``qd = v = [v_b, w_b (base frame), dth]``, the plant stepped by
:func:`~spacerobot.sim.rk4.lie_rk4_step` (RK4 on SE(3) x R^n, theory.md §10,
eq. (62) under the held tau); the planner, the controller, the dead zone and
every check act on the n joints ``q[7:]``, ``qd[6:]``
(:func:`spacerobot.model.family.family` gives the offsets).

This is the readable reference implementation; it accepts any planner and
controller that follow :mod:`spacerobot.control.protocols`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .._validate import Interrupt
from ..control.actuation import ActuatorConfig, DisturbanceConfig, saturate
from ..plan.capture import CapturePlanner, SpatialCapturePlanner
from ..control.deadzone import DeadZone
from ..model.family import attitude_deviation, family
from ..model.robot import N_BASE, Robot, accelerations
from .rk4 import lie_rk4_step, rk4_step
from ..control.protocols import Controller, Planner, reference_copy, state_row
from ..control.user import ControllerError, checked_call, checked_parts, initial_state

DEFAULT_RATE_LIMIT = 1e3
"""A state rate above this (m/s or rad/s) counts as divergence."""


class Stopped(Interrupt):
    """The run's stop flag was set (an interrupted sweep abandons its running cases)."""


def is_builtin(controller) -> bool:
    """The controller is exactly a built-in law; anything else is user code, called through :func:`~spacerobot.control.user.checked_call`."""
    from ..control.laws import BaselineController, NFTSMController

    return type(controller) in (NFTSMController, BaselineController)


@dataclass
class SimResult:
    """Time series of one closed-loop run, one row per recorded step.

    Attributes
    ----------
    t : ndarray, shape (n,), [s]
    q, qd : ndarray, shape (n, 3 + n_joints), or (n, 7 + n_joints) and (n, 6 + n_joints)
        Plant state ``[x0, y0, th0, th1, ..., thn]`` and its rates; for a
        spatial robot ``q = [r0, quat (x, y, z, w), th]`` and
        ``qd = [v_b, w_b (base frame), dth]`` (theory.md §10.1).
    q_md, qd_md, qdd_md : ndarray, shape (n, n_joints)
        Planned joint angles, rates and accelerations.
    u, tau : ndarray, shape (n, n_joints), [N m]
        Commanded input and delivered (dead-zone) torque held over
        ``[t_k, t_k + h)``; the last row is what would be applied at ``t_n``.
    delta_hat : ndarray, shape (n, n_joints), [N m]
        Controller state (its first n_joints entries), the ADC estimate.
    momentum : ndarray, shape (n, 3) or (n, 6)
        ``[p_x, p_y, L]``; for a spatial robot ``[p (3), L (3)]``, linear and
        angular momentum about the inertial origin in the inertial frame
        (:meth:`~spacerobot.model.spatial_robot.SpatialRobot.momentum`).
    energy : ndarray, shape (n,), [J]
    joint_work : ndarray, shape (n,), [J]
        ``sum_k tau_k . (q_m,k+1 - q_m,k)``, the work of the held torques.
    parts : ndarray, shape (n, 4, n_joints), optional
        The law's ``u_eq, u_sw, s, sigma`` per step (``u = k^-1 (u_eq + u_sw)``);
        NaN where the controller does not expose them.
    status : {"ok", "diverged", "limit", "controller_error"}
        ``"limit"``: a joint left its angle or rate limits (docs/theory.md
        eqs. (56)-(57)); the rows end with the first sample outside them.
    diverged_at : float or None
    diverged_values : dict
    limit_at : float or None
        Time of the first sample outside a joint limit [s].
    limit_values : dict
        ``{"joint", "kind", "value", "bound", "t_s"}`` of that sample.
    limit_message : str
        One line naming the joint, the time and the limit.
    q_meas, qd_meas : ndarray, shape (n, n_joints), or None
        The joint angles [rad] and rates [rad/s] the controller measured
        (plant plus sensor noise, docs/theory.md eq. (55)); ``None`` without noise.
    message : str or None
        For ``controller_error``: one line naming the user controller's class,
        method, the time and what was wrong.
    wall_s : float
    sigma_min, damping : ndarray, shape (n,), or None
        The capture planner's smallest row-normalised singular value of
        ``[g; J*]`` and its damping ``lambda`` [m] per step (theory.md §5);
        ``None`` for other planners.
    attitude : ndarray, shape (n,), [rad], or None
        The base attitude deviation per row, as the loop evaluated it (the
        base-kind hook ``attitude_deviation``: planar ``|th0(t) - th0(0)|``,
        spatial the angle of ``R0(0)^T R0(t)`` in [0, pi];
        :func:`spacerobot.model.family.attitude_deviation`); ``None`` for a
        result built without it.
    ee_speed_range : tuple of float, or None
        ``(min, max)`` of the planned end-effector speed over the rows
        [m/s], as the compiled loop accumulated it for its plant
        (``simulate_compiled(..., ee_speed_range=True)``; equal to
        :func:`spacerobot.study.metrics.planned_ee_speed_range` of the plant
        bit for bit); ``None`` when not computed.  Read it with
        :meth:`loop_ee_speed_range`, which drops it for a result whose rows
        were replaced.
    ee_speed_rows : tuple of ndarray, or None
        The ``(q, q_md, qd_md)`` arrays ``ee_speed_range`` was taken over.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_md: np.ndarray
    qd_md: np.ndarray
    qdd_md: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    delta_hat: np.ndarray
    momentum: np.ndarray
    energy: np.ndarray
    joint_work: np.ndarray
    parts: np.ndarray | None = None
    status: str = "ok"
    diverged_at: float | None = None
    diverged_values: dict = field(default_factory=dict)
    wall_s: float = 0.0
    sigma_min: np.ndarray | None = None
    damping: np.ndarray | None = None
    limit_at: float | None = None
    limit_values: dict = field(default_factory=dict)
    limit_message: str = ""
    q_meas: np.ndarray | None = None
    qd_meas: np.ndarray | None = None
    message: str | None = None
    attitude: np.ndarray | None = None
    ee_speed_range: tuple | None = None
    ee_speed_rows: tuple | None = field(default=None, repr=False, compare=False)

    def loop_ee_speed_range(self) -> tuple | None:
        """``ee_speed_range`` if the rows it was taken over are still this result's ``q``, ``q_md`` and
        ``qd_md`` (the same arrays: ``dataclasses.replace`` with other rows drops it), else ``None``."""
        r = self.ee_speed_rows
        if self.ee_speed_range is None or r is None or r[0] is not self.q or r[1] is not self.q_md \
                or r[2] is not self.qd_md:
            return None
        return self.ee_speed_range

    @property
    def steps(self) -> int:
        """Number of completed integration steps."""
        return self.t.size - 1


def spatial_plant_rhs(robot) -> Callable:
    """``f(t, q, v, tau) -> dv/dt`` of a SpatialRobot, eq. (62), with preallocated kernel buffers.

    ``D(th) dv/dt = [0_6; tau] - h(th, v)`` solved by Cholesky (the math of
    :meth:`~spacerobot.model.spatial_robot.SpatialRobot.forward_dynamics`, unchecked); ``q``, ``v`` contiguous,
    shapes (7 + n,), (6 + n,).
    """
    nv = robot.nv
    D, hv = np.empty(nv * nv), np.empty(nv)

    def f(t, q, v, tau):
        robot.kernels.mass_bias(q, v, robot.p, D, hv)
        return accelerations(D.reshape(nv, nv), hv, tau, n_base=6)

    return f


def plant_rhs(robot: Robot) -> Callable:
    """``f(t, x, tau)`` for ``x = [q; qd]``, eq. (5), with preallocated kernel buffers (planar robots)."""
    n = robot.n_q
    D, hv = np.empty(n * n), np.empty(n)

    def f(t, x, tau):
        q, qd = x[:n], x[n:]
        robot.kernels.mass_bias(np.ascontiguousarray(q), np.ascontiguousarray(qd), robot.p, D, hv)
        return np.concatenate([qd, accelerations(D.reshape(n, n), hv, tau)])

    return f


CHANNELS = ("q", "qd", "q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat", "momentum", "energy", "user_controller")
"""Recorded channels, in the order the divergence check visits them each step
(the compiled engine's ``SR_CH_*`` order)."""


def _json_number(v: float):
    return float(v) if np.isfinite(v) else repr(float(v))


def describe_fault(channel: int, index: int, value: float, t: float, rate_limit: float) -> dict:
    """The ``diverged_values`` record of the first bad value of a run (strict-JSON ready).

    Parameters
    ----------
    channel : int
        Index into :data:`CHANNELS`.
    index : int
        Entry within the channel's row.
    value : float
        The offending value (non-finite, or a rate above ``rate_limit``).
    t : float
        Time of the sample [s].
    rate_limit : float
        The divergence threshold on ``|qd|``.
    """
    reason = "non-finite" if not np.isfinite(value) else f"|value| above sim.rate_limit = {rate_limit!r}"
    return {"channel": CHANNELS[channel], "index": int(index), "value": _json_number(value), "reason": reason,
            "t_s": float(t)}


def first_fault(values: dict, rate_limit: float):
    """``(channel, index, value)`` of the first bad entry of one step's channels, or ``None``.

    Parameters
    ----------
    values : dict
        Channel name -> array; visited in :data:`CHANNELS` order.  ``qd`` is
        also bad above ``rate_limit``.
    rate_limit : float
    """
    for c, name in enumerate(CHANNELS):
        if name not in values:
            continue
        v = np.atleast_1d(np.asarray(values[name], dtype=float))
        bad = ~np.isfinite(v)
        if name == "qd":
            bad |= np.abs(v) > rate_limit
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            return c, i, float(v[i])
    return None


TIMES_CACHE = 8
"""Sample-time arrays :func:`sample_times` keeps (a sweep's cases share one or a few ``(rows, h)``)."""
_TIMES: dict = {}


def sample_times(rows: int, h: float) -> np.ndarray:
    """``np.arange(rows) * h`` [s], the same array read-only, built once per ``(rows, type(h), h)``.

    Parameters
    ----------
    rows : int
    h : float
        The step [s] (its type is in the key: an int step gives NumPy an int array).

    Returns
    -------
    ndarray, shape (rows,), read-only
        Shared by every result of these ``rows`` and ``h`` (the views of a reused workspace,
        ``result_from_records(copy=False)``): never written.
    """
    key = (rows, type(h), h)
    t = _TIMES.get(key)
    if t is None:
        t = np.arange(rows) * h
        t.setflags(write=False)
        if len(_TIMES) >= TIMES_CACHE:
            _TIMES.clear()
        _TIMES[key] = t
    return t


def result_from_records(h: float, rows: int, fault, rate_limit: float, wall_s: float, plan_info=None,
                        copy: bool = True, limits=None, noise=None, error: ControllerError | None = None,
                        base_q: int = N_BASE, base_v: int = N_BASE, **channels) -> SimResult:
    """A :class:`~spacerobot.sim.reference.SimResult` of the first ``rows`` recorded rows.

    Parameters
    ----------
    h : float
        Step [s].
    rows : int
        Good rows recorded.
    fault : tuple or None
        ``(channel, index, value)`` of the first bad value, found at ``t = rows h``.
    rate_limit : float
    wall_s : float
        Wall time of the loop [s].
    plan_info : ndarray, shape (>= rows, 2), optional
        ``[sigma_min, lambda]`` of the capture planner per row.
    copy : bool
        Copy the rows (needed when the buffers are reused, e.g. a caller's
        workspace); views otherwise.
    limits : RobotParams, optional
        The plant's joint limits: the result ends at the first good row
        outside them (:func:`spacerobot.sim.limits.first_violation`), with status
        ``"limit"``.  Both loops pass their rows through here, so they apply
        the same test.
    noise : tuple of ndarray, optional
        ``(n_q, n_qd)`` of the run: the result's ``q_meas``, ``qd_meas`` are
        the recorded joints plus them (the values both loops gave the law).
    error : ControllerError, optional
        The user controller failed at ``t = rows h``: ``status =
        "controller_error"`` with its message (``fault`` is then ignored),
        unless a joint limit was left before.
    base_q, base_v : int
        Base entries of the ``q`` and ``qd`` rows (3, 3 planar; 7, 6 spatial,
        :class:`spacerobot.model.family.Family`): the joints are
        ``q[:, base_q:]``, ``qd[:, base_v:]``.
    **channels : ndarray
        ``q, qd, q_md, qd_md, qdd_md, u, tau, delta_hat, momentum, energy,
        joint_work`` (and ``attitude``, ``parts``), each with at least ``rows`` rows.
    """
    violation = None
    if limits is not None and rows:
        from .limits import first_violation

        violation = first_violation(channels["q"][:rows, base_q:], channels["qd"][:rows, base_v:], limits)
        if violation is not None:  # the run ends at the first sample outside a limit, eqs. (56)-(57)
            rows, fault = violation.row + 1, None
    take = (lambda v: np.array(v[:rows])) if copy else (lambda v: v[:rows])
    if error is not None:
        fault = None
    if violation is not None:  # a limit left before the controller failed ends the run there
        error = None
    t_lim = violation.row * h if violation is not None else None
    measured = {}
    if noise is not None:  # x_meas = x + n exactly as the loops form it (the base is measured exactly)
        measured = {"q_meas": channels["q"][:rows, base_q:] + noise[0][:rows],
                    "qd_meas": channels["qd"][:rows, base_v:] + noise[1][:rows]}
    return SimResult(
        t=np.arange(rows) * h if copy else sample_times(rows, h),
        **{name: take(v) for name, v in channels.items()},
        status="limit" if violation is not None else "controller_error" if error is not None else (
            "diverged" if fault else "ok"),
        diverged_at=rows * h if fault else None,
        diverged_values=describe_fault(*fault, rows * h, rate_limit) if fault else {},
        wall_s=wall_s,
        sigma_min=None if plan_info is None else take(plan_info[:, 0]),
        damping=None if plan_info is None else take(plan_info[:, 1]),
        limit_at=t_lim,
        limit_values=violation.record(t_lim) if violation is not None else {},
        limit_message=violation.describe(t_lim) if violation is not None else "",
        **measured,
        message=str(error) if error is not None else None,
    )


def simulate(
    robot: Robot,
    deadzone: DeadZone,
    planner: Planner,
    controller: Controller,
    q0,
    qd0,
    h: float,
    n_steps: int,
    rate_limit: float = DEFAULT_RATE_LIMIT,
    progress: Callable[[int], None] | None = None,
    actuator: ActuatorConfig | None = None,
    disturbance: DisturbanceConfig | None = None,
    noise: tuple[np.ndarray, np.ndarray] | None = None,
    stop=None,
) -> SimResult:
    """Run the closed loop for ``n_steps`` steps of ``h`` from ``(q0, qd0)``.

    Parameters
    ----------
    robot : Robot or SpatialRobot
        The plant.
    deadzone : DeadZone
        Actuator between the controller's ``u`` and the plant's ``tau``.
    planner : Planner
    controller : Controller
    q0, qd0 : array_like, shape (3 + n,) each
        Initial state; for a SpatialRobot ``q0 = [r0, quat (x, y, z, w), th]``
        (7 + n, unit quaternion) and ``qd0 = [v_b, w_b (base frame), dth]`` (6 + n).
    h : float
        Step [s], > 0.
    n_steps : int
        Number of steps.
    rate_limit : float
        Divergence threshold on ``|qd|``.
    progress : callable, optional
        Called with the number of steps done, every 100 steps.
    actuator : ActuatorConfig, optional
        Saturation of ``u`` before the dead zone (see :mod:`spacerobot.control.actuation`).
    disturbance : DisturbanceConfig, optional
        Joint torque added after the dead zone.
    noise : tuple of ndarray, optional
        ``(n_q, n_qd)``, shape (n_steps + 1, n_joints) each: joint measurement
        noise seen by the controller at each step.
    stop : threading.Event, optional
        Checked every step; once set the run is abandoned with :class:`Stopped`.

    Returns
    -------
    SimResult
        Truncated at the last finite state if the run diverges, or before the
        step at which a user controller failed (``status =
        "controller_error"``).
    """
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    fam = family(robot)
    n, bq, bv, nm = fam.n_q, fam.base_q, fam.base_v, fam.n_momentum  # x = [q (n); qd]; joints q[bq:], qd[bv:]
    rows = int(n_steps) + 1
    nj = robot.n_joints
    rec = {name: np.full((rows, nj), np.nan) for name in ("q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat")}
    parts = np.full((rows, 4, nj), np.nan)
    u_max = actuator.u_max if actuator is not None else None
    disturbed = disturbance is not None and disturbance.active
    x_rec = np.empty((rows, fam.n_q + fam.n_v))
    mom = np.empty((rows, nm + 1))
    work = np.zeros(rows)
    info = np.full((rows, 2), np.nan)
    if fam.spatial:  # RK4 on SE(3) x R^n (theory.md §10 "Integration"), the exp map unchecked
        f_s, integ = spatial_plant_rhs(robot), robot._integrate
    else:
        f = plant_rhs(robot)

    x = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float)])
    if x.size != fam.n_q + fam.n_v:
        raise ValueError(f"q0, qd0: need {fam.n_q} and {fam.n_v} values for this robot, got {x.size} in all")
    z_p = planner.initial_state(x[bq:n])
    user = not is_builtin(controller)
    fault, error, m = None, None, rows
    try:
        z_c = initial_state(controller) if user else controller.initial_state()
    except ControllerError as exc:
        error, m, rows = exc, 0, 0
    wall0 = time.perf_counter()
    with np.errstate(all="ignore"):  # overflow and NaN are caught below and reported as divergence
        for k in range(rows):
            t = k * h
            if stop is not None and stop.is_set():
                raise Stopped()
            # divergence (row k is kept only if every channel is good): the state first
            fault = first_fault({"q": x[:n], "qd": x[n:]}, rate_limit)
            if fault:
                m = k
                break
            x_rec[k] = x
            robot.kernels.momentum_energy(x[:n], x[n:], robot.p, mom[k])
            ref = planner.reference(t, z_p)
            rec["q_md"][k], rec["qd_md"][k], rec["qdd_md"][k] = ref.q_md, ref.qd_md, ref.qdd_md
            info[k] = getattr(ref, "sigma_min", np.nan), getattr(ref, "damping", np.nan)
            # the controller gets copies of the measured state (joint noise, base exact) and of the
            # reference, and its state is recorded before the call (spacerobot.control.protocols)
            xm = x.copy()
            if noise is not None:
                xm[bq:n] += noise[0][k]
                xm[n + bv:] += noise[1][k]
            rec["delta_hat"][k] = state_row(z_c, nj)
            if user:
                try:
                    u, z_c_next = checked_call(controller, nj, t, xm[:n], xm[n:], reference_copy(ref), z_c, h)
                    law_parts = checked_parts(controller, nj, t)
                except ControllerError as exc:
                    error, m = exc, k
                    break
            else:
                u, z_c_next = controller(t, xm[:n], xm[n:], reference_copy(ref), z_c, h)
                law_parts = getattr(controller, "last_parts", None)
            if law_parts is not None:
                parts[k] = law_parts
            if u_max is not None:
                u = saturate(u, u_max)
            tau = deadzone(u) + (disturbance(t) if disturbed else 0.0)
            rec["u"][k], rec["tau"][k] = u, tau
            fault = first_fault(
                {"q_md": rec["q_md"][k], "qd_md": rec["qd_md"][k], "qdd_md": rec["qdd_md"][k], "u": u, "tau": tau,
                 "delta_hat": rec["delta_hat"][k], "momentum": mom[k, :nm], "energy": mom[k, nm]},
                rate_limit,
            )
            if fault:
                m = k
                break
            if k == rows - 1:
                break
            if fam.spatial:
                q_next, v_next = lie_rk4_step(lambda tt, qq, vv: f_s(tt, qq, vv, tau), t, x[:n], x[n:], h, integ)
                x_next = np.concatenate([q_next, v_next])
            else:
                x_next = rk4_step(lambda tt, xx: f(tt, xx, tau), t, x, h)
            work[k + 1] = work[k] + tau @ (x_next[bq:n] - x[bq:n])
            z_p = rk4_step(planner.derivative, t, z_p, h)
            x, z_c = x_next, z_c_next
            if progress is not None and (k + 1) % 100 == 0:
                progress(k + 1)
    wall = time.perf_counter() - wall0
    attitude = np.zeros(x_rec.shape[0])
    attitude[:m] = attitude_deviation(robot, x_rec[:m, :n])  # the base-kind hook, as the compiled loop records it
    return result_from_records(
        h, m, fault, rate_limit, wall, copy=False, error=error,  # the buffers are this call's own
        q=x_rec[:, :n], qd=x_rec[:, n:], **rec, momentum=mom[:, :nm], energy=mom[:, nm], joint_work=work,
        parts=parts, attitude=attitude,
        plan_info=info if isinstance(planner, (CapturePlanner, SpatialCapturePlanner)) else None,
        limits=robot.params, noise=noise,
        base_q=bq, base_v=bv,
    )
