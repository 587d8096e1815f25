"""The compiled closed loop: planner, law, actuator and plant in C, GIL released.

:func:`simulate_compiled` has the signature and result of
:func:`spacerobot.sim.reference.simulate` and reproduces it step for step (tests hold
them together on every branch).  It runs the built-in
:class:`~spacerobot.plan.rns.RNSPlanner` with any controller:

- :class:`~spacerobot.control.laws.NFTSMController` and
  :class:`~spacerobot.control.laws.BaselineController` (computed torque, SMC)
  run in C;
- any other object with the Controller protocol (``initial_state()``,
  ``__call__(t, q, qd, ref, z, h) -> (u, z_next)``) is called from the C loop
  once per control period, with the GIL taken for that call only (the
  MuJoCo ``mjcb_control`` pattern): the plant, planner and recording stay in C.

The planner plans on its own ``robot`` and a built-in law computes D*, h*
from its own ``robot`` (the model, theory.md §1); only the plant's RK4 uses
``robot``, exactly as in :func:`spacerobot.sim.reference.simulate`.

The plant is a planar :class:`~spacerobot.model.robot.Robot` or a
:class:`~spacerobot.model.spatial_robot.SpatialRobot` (theory.md §10.1: ``q`` of
7 + n entries with the base quaternion (x, y, z, w), ``qd`` of 6 + n; the plant
stepped by Lie-group RK4 as :func:`spacerobot.sim.rk4.lie_rk4_step`; the 3-D RNS
planner with the exact attitude rows; momentum ``[p (3), L (3)]``).  The same C
laws serve both (engine_chain.h's base-kind hooks).  Spatial robots run the
RNS planner only (no compiled spatial capture planner yet).

User-supplied planners run on the reference loop in :mod:`spacerobot.sim.reference`.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from . import _engine
from ..control.actuation import ActuatorConfig, DisturbanceConfig
from ..control.laws import BaselineController, ComputedTorqueGains, NFTSMController, NFTSMGains
from ..control.deadzone import DeadZone
from ..model.family import family, is_spatial
from ..model.robot import Robot
from ..model.spatial_robot import SpatialRobot
from ..plan.capture import CapturePlanner, CaptureReference, SpatialCapturePlanner
from ..plan.rns import RNSPlanner
from ..control.protocols import Reference
from .plan_cache import PlanCache, plan_key
from .reference import DEFAULT_RATE_LIMIT, SimResult, result_from_records
from ..control.user import ControllerError

Workspace = _engine.Workspace
LAWS = {"nftsm": 0, "computed_torque": 1, "smc": 2, "user": 3}
"""``sr_case_t.law`` codes (engine.h SR_LAW_*)."""
DZ_INVERSE_CODES = {"none": 0, "switching": 1, "smooth": 2}


def _builtin(controller) -> bool:
    """The controller is exactly a built-in law (a subclass may override it, so it runs as Python)."""
    return type(controller) in (NFTSMController, BaselineController)


def _law_fields(controller, n: int) -> dict:
    """The law's part of ``sr_case_t``; unused fields hold inert defaults."""
    nftsm = controller.gains if type(controller) is NFTSMController else NFTSMGains(
        alpha=(2.0,) * n, beta=(5.0,) * n, mu1=(2.0,) * n, mu2=(2.0,) * n, delta_hat0=(0.0,) * n)
    fields = {
        "alpha": list(nftsm.alpha), "beta": list(nftsm.beta), "gamma1": nftsm.gamma1, "gamma2": nftsm.gamma2,
        "mu1": list(nftsm.mu1), "mu2": list(nftsm.mu2), "r1": nftsm.r1, "r2": nftsm.r2,
        "epsilon": list(nftsm.epsilon), "delta_hat0": list(nftsm.delta_hat0), "adc": bool(nftsm.adc),
        "boundary_layer": nftsm.boundary_layer,
        "kp": [1.0] * n, "kd": [1.0] * n, "lam": [1.0] * n, "reach_gain": [0.0] * n, "phi": 1.0, "width": 1.0,
        "dz_inverse": 0, "adapt": False,
    }
    if type(controller) is NFTSMController:
        fields["law"] = LAWS["nftsm"]
    elif type(controller) is BaselineController:
        g = controller.gains
        ct = isinstance(g, ComputedTorqueGains)
        fields.update(
            law=LAWS["computed_torque" if ct else "smc"], lam=list(g.lam), dz_inverse=DZ_INVERSE_CODES[g.dz_inverse],
            width=g.width, adapt=bool(g.adapt), epsilon=list(g.epsilon), delta_hat0=list(g.delta_hat0),
        )
        if ct:
            fields.update(kp=list(g.kp), kd=list(g.kd))
        else:
            fields.update(reach_gain=list(g.reach_gain), phi=g.phi)
    else:  # delta_hat0: the recorded row of the one initial_state() call, set by simulate_compiled
        fields.update(law=LAWS["user"], delta_hat0=[0.0] * n)
    return fields


def case_struct(robot: Robot | SpatialRobot, deadzone: DeadZone, planner: RNSPlanner | CapturePlanner, controller, h,
                n_steps, rate_limit, actuator: ActuatorConfig | None = None, disturbance: DisturbanceConfig | None = None,
                noisy: bool = False) -> dict:
    """The fields of the C ``sr_case_t`` for one run."""
    spatial = is_spatial(robot)
    if not isinstance(planner, (RNSPlanner, CapturePlanner, SpatialCapturePlanner)):
        raise ValueError(
            "the compiled engine runs only the built-in RNSPlanner and CapturePlanner; "
            "use spacerobot.sim.reference.simulate (engine = 'python') for a custom planner"
        )
    if not callable(controller) or not hasattr(controller, "initial_state"):
        raise ValueError(f"controller: needs initial_state() and __call__ (the Controller protocol), got {type(controller).__name__}")
    n = robot.n_joints
    if spatial and not _engine.supported(n, True):
        raise ValueError(f"the compiled engine is not built for spatial chains of {n} joints "
                         f"(at most {_engine.MAX_SPATIAL_JOINTS})")
    if not spatial and not _engine.supported(n):
        raise ValueError(f"the compiled engine is not built for {n} links (at most {_engine.MAX_LINKS})")
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    builtin = _builtin(controller)
    dist = disturbance if disturbance is not None and disturbance.active else None
    capture = isinstance(planner, (CapturePlanner, SpatialCapturePlanner))
    if capture and isinstance(planner, SpatialCapturePlanner) != spatial:
        raise ValueError(f"planner: a {type(planner).__name__} cannot plan for a {'spatial' if spatial else 'planar'} robot")
    exact = (planner.attitude_row if capture else planner.mode) == "exact"
    if spatial and not exact:
        raise ValueError(f"planner mode: a spatial RNS plan uses the exact attitude rows, got {planner.mode!r}")
    return {
        "n_links": n,
        "spatial": spatial,
        "p": robot.p.tolist(),
        "p_model": controller.robot.p.tolist() if builtin else robot.p.tolist(),
        "p_plan": _planner_params(robot, planner),
        "dz_k": list(deadzone.k),
        "dz_plus": list(deadzone.d_plus),
        "dz_minus": list(deadzone.d_minus),
        "planner_exact": exact,
        "att_rows": list(planner.rows) if spatial and not capture else [3, 4, 5] if spatial else [],  # G_w (RNSPlanner.rows)
        "xi": [0.0] * n if capture else planner.xi.tolist(),
        "capture": (spatial_capture_struct(planner) if spatial else capture_struct(planner)) if capture else None,
        **_law_fields(controller, n),
        "k_ctrl": controller.k.tolist() if builtin else [1.0] * n,
        "u_max": list(actuator.u_max) if actuator is not None else [float("inf")] * n,
        "disturbed": dist is not None,
        "dist_amp": list(dist.amplitude) if dist else [0.0] * n,
        "dist_freq": list(dist.frequency) if dist else [0.0] * n,
        "dist_phase": list(dist.phase) if dist else [0.0] * n,
        "noisy": bool(noisy),
        "h": float(h),
        "rate_limit": float(rate_limit),
        "n_steps": int(n_steps),
    }


def _planner_params(robot: Robot, planner: RNSPlanner | CapturePlanner) -> list:
    """The parameters the planner plans on: its own robot (the model, theory.md §1), which must be a chain like the plant."""
    model = planner.robot
    if is_spatial(model) != is_spatial(robot):
        raise ValueError("planner: its robot and the plant must both be planar or both spatial")
    if model.n_joints != robot.n_joints:
        raise ValueError(f"planner: its robot has {model.n_joints} links, the plant {robot.n_joints}")
    return model.p.tolist()


def capture_struct(planner: CapturePlanner) -> dict:
    """The capture fields of ``sr_case_t`` (target, gain, damping rule, secondary objective)."""
    t = planner.target
    return {
        "center": [float(v) for v in t.center],
        "velocity": [float(v) for v in t.velocity],
        "spin": float(t.spin),
        "grasp_offset": [float(v) for v in t.grasp_offset],
        "capture_time": float(t.capture_time),
        "gain": float(planner.gain),
        "damping_threshold": float(planner.damping_threshold),
        "damping_max": float(planner.damping_max),
        "null_gain": float(planner.null_gain),
    }


def spatial_capture_struct(planner: SpatialCapturePlanner) -> dict:
    """The spatial capture fields of ``sr_case_t`` (theory.md eqs. (71)-(78)), from the planner and its model.

    ``r_cm``, ``R0`` and the bodies' masses, CoMs and joint axes are the model's
    (``SpatialRobot.center_of_mass``'s), ``d0`` the planner's own.
    """
    from ..model.spatial_robot import quat_to_matrix

    t, model = planner.target, planner.robot
    params, q0 = model.params, np.asarray(planner.q0, float)
    links = params.lumped_links()
    return {
        "center": list(t.center), "velocity": list(t.velocity), "omega": t.omega.tolist(),
        "orientation": np.asarray(t.orientation, float).ravel().tolist(), "grasp_offset": list(t.grasp_offset),
        "capture_time": float(t.capture_time), "gain": float(planner.gain),
        "damping_threshold": float(planner.damping_threshold), "damping_max": float(planner.damping_max),
        "null_gain": float(planner.null_gain), "d0": np.asarray(planner.d0, float).tolist(),
        "rcm": model.center_of_mass(q0).tolist(), "R0": quat_to_matrix(q0[3:7]).ravel().tolist(),
        "quat0": q0[3:7].tolist(), "qm0": q0[7:].tolist(),
        "body_mass": [float(params.base.mass)] + [float(l.mass) for l in links],
        "body_com": np.ravel([params.base.com] + [l.com for l in links]).astype(float).tolist(),
        "joint_axis": np.ravel([l.axis for l in links]).astype(float).tolist(),
    }


def compiled_plan_rate(robot: Robot | SpatialRobot, planner: RNSPlanner, q_m) -> np.ndarray:
    """``qd_md`` of the compiled RNS planner at joints ``q_m`` (``sr_rns_eval``: what the compiled loop plans there).

    The compiled planner equals :meth:`~spacerobot.plan.rns.RNSPlanner.rate` to rounding, not bit for bit; a run that must start
    exactly on the plan the compiled loop follows (``initial.on_plan``) takes its rate from here.

    Parameters
    ----------
    robot : Robot or SpatialRobot
        The plant (the planner plans on its own model).
    planner : RNSPlanner
    q_m : array_like, shape (n,), [rad]

    Returns
    -------
    ndarray, shape (n,), [rad/s]
    """
    n = robot.n_joints
    ones = (1.0,) * n
    still = BaselineController(robot, ComputedTorqueGains(kp=ones, kd=ones, lam=ones, delta_hat0=(0.0,) * n,
                                                          dz_inverse="none"), ones)  # never called: the planner alone runs
    wall = DeadZone(k=ones, d_plus=(1e300,) * n, d_minus=(-1e300,) * n)
    case = case_struct(robot, wall, planner, still, 0.01, 1, DEFAULT_RATE_LIMIT)
    return _engine.rns_eval(case, np.ascontiguousarray(q_m, dtype=float))[0]


def simulate_compiled(
    robot: Robot,
    deadzone: DeadZone,
    planner: RNSPlanner,
    controller,
    q0,
    qd0,
    h: float,
    n_steps: int,
    rate_limit: float = DEFAULT_RATE_LIMIT,
    progress: Callable[[int], None] | None = None,
    actuator: ActuatorConfig | None = None,
    disturbance: DisturbanceConfig | None = None,
    noise: tuple[np.ndarray, np.ndarray] | None = None,
    workspace: Workspace | None = None,
    stop=None,
    copy: bool | None = None,
    ee_speed_range: bool = False,
    plan_cache: PlanCache | None = None,
) -> SimResult:
    """Run the closed loop in C; same arguments and result as :func:`spacerobot.sim.reference.simulate`.

    Parameters
    ----------
    workspace : Workspace, optional
        Preallocated buffers to reuse across runs (at least ``n_steps``).
        The returned arrays are then copies, never views of it (unless
        ``copy`` is false); without one, the result's arrays are views of the
        fresh buffers of this run.
    stop : threading.Event, optional
        Checked before each call of a Python controller; once set the run is
        abandoned with :class:`~spacerobot.sim.reference.Stopped` (the built-in laws run
        to the end of the case, which the memory limit keeps to seconds).
    copy : bool, optional
        With ``workspace``: ``False`` returns views of it, valid until its next
        run (a sweep summarizes each case before the next; no 2.5 MB copy per
        case).  Default: copy when a workspace is given.
    ee_speed_range : bool
        Planar: the result's ``ee_speed_range``, ``(min, max)`` of the
        planned end-effector speed over its rows [m/s], accumulated by the
        loop as it runs (the plan's cos/sin of ``q_md`` reused; the speed
        does not depend on the base pose, theory.md eq. (43);
        :func:`spacerobot.study.metrics.planned_ee_speed_range` of the plant
        and the result bit for bit) instead of a second pass over the rows;
        ``None`` when not asked, spatial, or when the rows end at a joint
        limit before the loop's last row.
    plan_cache : PlanCache, optional
        Plans of earlier runs (a sweep's thread keeps one): when it holds
        this run's :func:`~spacerobot.sim.plan_cache.plan_key`, the loop
        replays that plan instead of planning (the same rows bit for bit;
        the planner's share of the loop is saved, 13.5 % of the instructions
        of a paper-case run under a model error); otherwise a run that
        records every row leaves its plan there.

    Notes
    -----
    A Python controller that fails (raises, ``sys.exit`` included, or returns
    something other than ``(u, z_next)``) stops the run at that step: the
    result then has ``status = "controller_error"`` and the rows before it,
    as :func:`spacerobot.sim.reference.simulate` gives.
    """
    error = None
    fam = family(robot)
    spatial = fam.spatial
    ws = Workspace(int(n_steps), robot.n_joints, spatial) if workspace is None else workspace
    nq, nqd = (np.ascontiguousarray(a, dtype=float) for a in noise) if noise is not None else (None, None)
    wall0 = time.perf_counter()
    try:
        case = case_struct(robot, deadzone, planner, controller, h, n_steps, rate_limit, actuator, disturbance,
                           noise is not None)
        q0 = np.ascontiguousarray(q0, dtype=float)
        qd0 = np.ascontiguousarray(qd0, dtype=float)
        user = None
        if case["law"] == LAWS["user"]:  # a fresh reference of the planner's type each step (spacerobot.control.protocols)
            ref_type = CaptureReference if isinstance(planner, (CapturePlanner, SpatialCapturePlanner)) else Reference
            user = _engine.user_law(controller, robot.n_joints, float(h), ref_type, stop, spatial)
            case["delta_hat0"] = user.initial_row().tolist()
        key = plan_key(case, q0) if plan_cache is not None else None
        plan = plan_cache.get(key) if key is not None else None
        rows, fault = _engine.run(case, q0, qd0, ws, user, nq, nqd, ee_speed_range and not spatial, plan)
        if key is not None and plan is None:
            plan_cache.keep_run(key, ws, n_steps, rows, fault)
    except ControllerError as exc:
        error, rows, fault = exc, exc.rows, None
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(max(rows - 1, 0))
    res = result_from_records(
        h, rows, fault, rate_limit, wall, error=error,  # a fresh workspace is the result's own
        copy=(workspace is not None) if copy is None else bool(copy and workspace is not None),
        q=ws.q, qd=ws.qd, q_md=ws.q_md, qd_md=ws.qd_md, qdd_md=ws.qdd_md, u=ws.u, tau=ws.tau,
        delta_hat=ws.delta_hat, momentum=ws.momentum[:, :-1], energy=ws.momentum[:, -1], joint_work=ws.joint_work,
        parts=ws.parts, attitude=ws.attitude,
        plan_info=ws.plan_info if isinstance(planner, (CapturePlanner, SpatialCapturePlanner)) else None,
        limits=robot.params,  # planar or spatial: the same rule, eqs. (56)-(57)
        noise=(nq, nqd) if noise is not None else None, base_q=fam.base_q, base_v=fam.base_v,
    )
    if ee_speed_range and not spatial and rows and res.t.size == rows:  # the loop's rows, not cut at a limit
        res.ee_speed_range = (float(ws.ee_speed_range[0]), float(ws.ee_speed_range[1]))
        res.ee_speed_rows = (res.q, res.q_md, res.qd_md)
    return res
