"""From a validated :class:`~spacerobot.study.schema.CaseConfig` to a simulated, summarized case."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import warnings

import numpy as np

from ..plan.capture import CapturePlanner, SpatialCapturePlanner
from .config import reduced_inertia_at_start
from .schema import CAPTURE_MODE, CaseConfig, ConfigError
from .._validate import show
from ..control.laws import (PAPER_LIGHTEST_REDUCED_INERTIA, BaselineController, NFTSMController, epsilon_bound,
                            transferred_epsilon)
from ..model.robot import Robot
from ..sim.engine import compiled_plan_rate, simulate_compiled
from .metrics import capture_miss, capture_summary, summarize
from ..model.params import relative_difference
from ..plan.rns import RNSPlanner
from ..sim.reference import SimResult, simulate
from . import spatial_output
from .spatial_chain import SpatialChain
from .spatial_chain import relative_difference as spatial_relative_difference

EE_COLUMNS = ["ee_x", "ee_y", "ee_vx", "ee_vy"]
"""The actual end effector r_E [m] and its velocity J(q) qd [m/s], in every mode."""
CAPTURE_COLUMNS = ["grasp_x", "grasp_y", "pd_x", "pd_y", "sigma_min", "damping"]
"""Extra columns of a capture case: grasp point, desired path p_d, planner diagnostics."""


def timeseries_columns(n_links: int, parts: bool = False, capture: bool = False, measured: bool = False) -> list[str]:
    """Columns of ``timeseries_<case>.csv`` for a chain of ``n_links`` links.

    ``t``, the state, the plan ``th_d``, ``dth_d``, ``ddth_d`` (q_md, its rate
    and acceleration), ``u``, ``tau``, ``dhat``, momentum and energy, then
    :data:`EE_COLUMNS`.  With ``measured`` (sensor noise on), the angles and
    rates the controller measured, ``th1_meas.., dth1_meas..``; with
    ``parts``, the law's ``u_eq1.., u_sw1.., s1.., sigma1..`` (built-in laws
    only: u = k^-1 (u_eq + u_sw)); with ``capture``, the
    :data:`CAPTURE_COLUMNS` last.
    """
    j = range(1, n_links + 1)
    cols = (
        ["t", "x0", "y0"] + [f"th{i}" for i in range(n_links + 1)]
        + ["dx0", "dy0"] + [f"dth{i}" for i in range(n_links + 1)]
        + [f"th{i}_d" for i in j] + [f"dth{i}_d" for i in j] + [f"ddth{i}_d" for i in j]
        + [f"u{i}" for i in j] + [f"tau{i}" for i in j] + [f"dhat{i}" for i in j]
        + ["px", "py", "L", "T"] + EE_COLUMNS
    )
    if measured:
        cols += [f"th{i}_meas" for i in j] + [f"dth{i}_meas" for i in j]
    if parts:
        cols += [f"{name}{i}" for name in ("u_eq", "u_sw", "s", "sigma") for i in j]
    return cols + (CAPTURE_COLUMNS if capture else [])


def result_columns(res: SimResult, planner=None) -> list[str]:
    """:func:`timeseries_columns` of a result (what :func:`timeseries_table` holds)."""
    if spatial_output.is_spatial_result(res):
        return spatial_output.timeseries_columns(res.q_md.shape[1], has_parts(res), res.q_meas is not None,
                                                 isinstance(planner, SpatialCapturePlanner))
    return timeseries_columns(res.q_md.shape[1], has_parts(res), isinstance(planner, CapturePlanner),
                              res.q_meas is not None)




@dataclass
class CaseRun:
    """A finished case: its objects, time series and summary record."""

    case: CaseConfig
    robot: Robot
    result: SimResult
    summary: dict
    planner: object = None


def make_controller(case: CaseConfig, model: Robot):
    """The controller ``[controller] type`` names, on the robot model ``model``.

    Raises
    ------
    ConfigError
        A ``"python"`` controller that cannot be imported or constructed
        (the message names ``controller.class`` or ``controller.options``).
    """
    g, k = case.controller, case.deadzone.k
    kind = case.controller_type
    if kind == "nftsm":
        return NFTSMController(model, g, k)
    if kind in ("computed_torque", "smc"):
        return BaselineController(model, g, k)
    try:
        return g.build(model)
    except ValueError as exc:
        raise ConfigError(f"controller.{exc}") from None


WARN_FACTOR = 2.0
"""A set epsilon is warned above this many times its bound (eq. (33a)): the bound is the paper's own rate, so a
robot a little lighter than the paper's is not worth a line, one that adapts twice as fast or more is."""


def gain_warnings(case: CaseConfig) -> list[str]:
    """One line for a law gain that adapts more than :data:`WARN_FACTOR` times faster than the paper's law does on
    its robot (theory.md eq. (33a)).

    The NFTSM's ``epsilon_i`` acts on joint i's acceleration in proportion to ``epsilon_i / D*_ii^2``; above
    :func:`~spacerobot.control.laws.epsilon_bound` a light joint's dead-zone estimate grows faster than the
    paper's did, its switching with it, until the joint chatters or leaves its rate limit.  The line names the
    joints, their ``D*_ii`` and bounds, and a value that meets them.  An unset ``epsilon`` meets them by
    construction.
    """
    g = case.controller
    if case.controller_type != "nftsm" or not g.adc:
        return []
    d = reduced_inertia_at_start(case)
    bound = epsilon_bound(d)
    eps = np.asarray(g.epsilon)
    over = np.flatnonzero(eps > WARN_FACTOR * bound)
    if over.size == 0:
        return []
    joints = "; ".join(f"joint {i + 1}: {eps[i]:.3g} > {bound[i]:.3g} (D*_{i + 1}{i + 1} = {d[i]:.3g} kg m^2)"
                       for i in over)
    fix = [min(e, b) for e, b in zip(eps.tolist(), transferred_epsilon(d))]
    return [f"controller.epsilon adapts more than {WARN_FACTOR:g} times faster than the paper's law on {joints}; "
            f"bound 0.5 (D*_ii / "
            f"{PAPER_LIGHTEST_REDUCED_INERTIA:.7g} kg m^2)^2, docs/theory.md eq. (33a): the joint may chatter and leave "
            f"its rate limit; epsilon = {show(fix)} meets it"]


def build(case: CaseConfig):
    """The plant, dead zone, planner and controller of a case.

    Returns
    -------
    robot : Robot
        The plant.
    deadzone : DeadZone
    planner : RNSPlanner or CapturePlanner
        ``CapturePlanner`` when ``[planner] mode = "capture"`` (theory.md §5).
    controller : object
        The law of ``[controller] type``.  The planner and the controller
        both work on ``[model]``, the robot as the onboard software knows it
        (theory.md §1; the plant itself when that matches).
    """
    robot, planner, model = _plant_and_plan(case)
    return robot, case.deadzone, planner, make_controller(case, model)


def _plant_and_plan(case: CaseConfig):
    """The plant, the planner and the model both the planner and the controller work on (theory.md §1)."""
    robot = robot_of(case.robot)
    model = robot if case.model_matches_plant else robot_of(case.model)
    pc = case.planner
    if pc.mode == CAPTURE_MODE and isinstance(case.robot, SpatialChain):  # theory.md eqs. (71)-(78)
        planner = SpatialCapturePlanner(model, case.target.spatial_target(), np.array(case.initial.q), pc.capture_gain,
                                        pc.damping_threshold, pc.damping_max, pc.null_gain)
    elif pc.mode == CAPTURE_MODE:
        planner = CapturePlanner(model, case.target.target(), np.array(case.initial.q), pc.capture_gain,
                                 pc.attitude_row, pc.damping_threshold, pc.damping_max, pc.null_gain)
    else:
        planner = RNSPlanner(model, np.array(pc.xi), pc.mode, pc.accel_limit_deg_s2)
    return robot, planner, model


def robot_of(params):
    """The robot of a case's ``[robot]`` or ``[model]``: a planar :class:`~spacerobot.model.robot.Robot` or a :class:`~spacerobot.model.spatial_robot.SpatialRobot`."""
    return Robot(params.params if isinstance(params, SpatialChain) else params)


def compiled_runs_spatial(n: int) -> bool:
    """This build's compiled loop runs spatial chains of ``n`` joints (theory.md §10.12)."""
    from ..sim import _engine

    return int(getattr(_engine, "MAX_SPATIAL_JOINTS", 0)) >= n


def initial_velocity(case: CaseConfig, robot, planner, compiled: bool = False) -> tuple:
    """``qd(0)`` of a case: ``initial.qd``, or with ``initial.on_plan`` the plan's start (theory.md eqs. (43), (65)).

    On the plan the joints move at ``qd_md(0) = planner.rate(q_m(0))`` (``B xi``
    planar, ``P xi`` spatial, from the model) and the base at the plant's
    zero-momentum reaction ``-D_b^-1 D_bm qd_md(0)`` (the same formula for both
    families, D of the plant at q(0)), so the run starts with zero tracking
    error and zero momentum.  ``compiled``: the rate is the compiled planner's
    (:func:`spacerobot.sim.engine.compiled_plan_rate`), the plan that loop
    follows, so the tracking error at t = 0 is exactly zero there too (the two
    planners agree only to rounding, and a law's sgn(sigma) at sigma = 0 would
    otherwise take the rounding's sign).

    Returns
    -------
    tuple of float
        ``qd(0)``, shape (n_v,).
    """
    if not case.initial.on_plan:
        return case.initial.qd
    q0 = np.array(case.initial.q)
    nb = robot.nv - robot.n_joints if hasattr(robot, "nv") else robot.n_q - robot.n_joints
    q_m = q0[q0.size - robot.n_joints:]
    w = np.asarray(compiled_plan_rate(robot, planner, q_m) if compiled else planner.rate(q_m), float)
    D = robot.mass_matrix(q0)
    vb = -np.linalg.solve(D[:nb, :nb], D[:nb, nb:] @ w)
    return tuple(float(x) for x in np.r_[vb, w])


PLAN_CHECK_CACHE = 4096
"""Plans remembered by :func:`check_plan_limits` (keyed by everything the plan depends on)."""
_PLAN_CHECKS: dict = {}


SINGULAR_TASK_SIGMA = 1e-6
"""A capture task whose row-normalised rows have a smallest singular value below this at the start is singular
(theory.md eq. (54)): rounding, not the robot, decides the plan there, so the case is refused."""


def capture_start(case: CaseConfig) -> tuple[float, int, float] | None:
    """The capture task's margin at the start: ``(sigma_min, joint, share)``, or ``None`` for an RNS case.

    ``sigma_min`` is the planner's own, of its row-normalised task rows at ``initial.q`` (theory.md eq. (54));
    ``joint`` (0-based) is the joint whose column of the generalized Jacobian J* (theory.md §5, §10.10) is the
    shortest and ``share`` its length over the longest: a joint whose motion the end effector does not see
    (a tool on the last roll axis) makes the task singular.
    """
    if case.planner.mode != CAPTURE_MODE:
        return None
    robot, planner, model = _plant_and_plan(case)
    n = model.n_joints
    q0 = np.asarray(case.initial.q, dtype=float)
    sigma = float(planner.reference(0.0, planner.initial_state(q0[q0.size - n:])).sigma_min)
    D = model.mass_matrix(q0)
    nb = D.shape[0] - n
    J = np.asarray(model.end_effector_jacobian(q0))[:3 if nb == 6 else 2]  # the position rows
    Js = J[:, nb:] - J[:, :nb] @ np.linalg.solve(D[:nb, :nb], D[:nb, nb:])  # J* = J_m - J_b D_b^-1 D_bm
    lengths = np.linalg.norm(Js, axis=0)
    joint = int(lengths.argmin())
    return sigma, joint, float(lengths[joint] / lengths.max())


def capture_start_message(case: CaseConfig) -> str | None:
    """What :func:`capture_start` says of a case whose task is singular at the start (refused) or starts below
    the damping threshold (warned), else ``None``."""
    margin = capture_start(case)
    if margin is None or margin[0] >= case.planner.damping_threshold:
        return None
    sigma, joint, share = margin
    where = (f"at initial.q = {show(list(case.initial.q))}: sigma_min = {sigma:.3g} of the row-normalised task rows "
             f"(docs/theory.md eq. (54)); joint {joint + 1} moves the end effector {share:.3g} times as much as "
             f"the joint that moves it most{' (the tool lies on or near its axis)' if share < 1e-2 else ''}")
    if sigma < SINGULAR_TASK_SIGMA:
        return (f"planner.mode: the capture task is singular from the start {where}: the tool lies on its axis, "
                "or the arm is stretched; move the tool off that axis or start from another pose")
    return (f"the capture task starts below planner.damping_threshold = {case.planner.damping_threshold:g} {where}: "
            "the plan is damped from the first step")


def check_plan_limits(case: CaseConfig) -> None:
    """Refuse a case whose plan leaves the robot's joint limits (docs/theory.md eqs. (56)-(57)).

    The plan does not depend on the plant, so it is computed alone before
    anything is simulated (:func:`spacerobot.sim.limits.plan_rows`: by the
    compiled planner for ``sim.engine = "compiled"``, by the Python planner
    for the reference loop).  Only
    for a robot with finite ``joint_lower``, ``joint_upper`` or
    ``joint_velocity``, and once per distinct plan.

    A capture case whose task is singular from the start is refused here too (:func:`capture_start_message`).

    Raises
    ------
    ConfigError
        ``robot.joint_upper: the plan: joint 2 (th2) reaches ... at t = ... s, ...``.
    """
    from ..sim.limits import plan_violation

    message = capture_start_message(case)
    if message is not None and message.startswith("planner.mode:"):
        raise ConfigError(message)

    if not case.robot.has_motion_limits:
        return
    r = case.robot
    _, planner, _ = _plant_and_plan(case)
    # the plan depends on the planner's settings and its own robot (not on the plant it is run against)
    compiled = case.sim.engine == "compiled"
    key = (case.planner, case.target, np.asarray(planner.robot.p).tobytes(), case.initial.q, case.sim.h,
           case.sim.n_steps, r.joint_lower, r.joint_upper, r.joint_velocity, compiled)
    if key not in _PLAN_CHECKS:  # a sweep's cases often share one plan (a grid over gains, plant_only draws)
        if len(_PLAN_CHECKS) >= PLAN_CHECK_CACHE:
            _PLAN_CHECKS.clear()
        params = r.params if isinstance(r, SpatialChain) else r  # the plant's SpatialParams or RobotParams
        _PLAN_CHECKS[key] = plan_violation(planner, np.array(case.initial.q), params, case.sim.h, case.sim.n_steps,
                                           compiled)
    why = _PLAN_CHECKS[key]
    if why is not None:
        key = "joint_velocity" if "velocity limit" in why else ("joint_lower" if "lower limit" in why else "joint_upper")
        raise ConfigError(f"robot.{key}: {why}")


def run_case(case: CaseConfig, progress: Callable[[int], None] | None = None, warn: bool = True,
             controller=None, stop=None, workspace=None, plan_cache=None) -> CaseRun:
    """Simulate one case with the engine its config names and summarize it.

    Parameters
    ----------
    case : CaseConfig
    progress : callable, optional
        Called with the number of steps done.
    warn : bool
        Warn (``UserWarning``) when the plan breaks the eq. (15) limit; the
        result is in ``summary["plan_accel_within_limit"]`` either way.
    controller : object, optional
        A controller already built for this case (by :func:`build`); a
        fresh one otherwise.
    stop : threading.Event, optional
        Handed to the loop (see :func:`spacerobot.sim.reference.simulate`).
    workspace : spacerobot.sim.engine.Workspace, optional
        Recording buffers the compiled loop reuses (a sweep's thread keeps
        one): the result's arrays are then views of it, valid until its next
        run.  Ignored by the reference loop.
    plan_cache : spacerobot.sim.plan_cache.PlanCache, optional
        Plans the compiled loop replays for cases of the same plan inputs (a
        sweep's thread keeps one; the same numbers bit for bit).  Ignored by
        the reference loop.
    """
    robot, planner, model = _plant_and_plan(case)
    controller = make_controller(case, model) if controller is None else controller
    if warn:
        start = capture_start_message(case)
        for line in gain_warnings(case) + ([start] if start is not None else []):
            warnings.warn(line, stacklevel=2)
    engine = case.sim.engine
    if engine == "compiled" and isinstance(case.robot, SpatialChain) and not compiled_runs_spatial(robot.n_joints):
        engine = "python"  # this build's compiled loop has no spatial chains of this length
    qd0 = initial_velocity(case, robot, planner, compiled=engine == "compiled")
    args = (robot, case.deadzone, planner, controller, case.initial.q, qd0, case.sim.h, case.sim.n_steps)
    extra = dict(rate_limit=case.sim.rate_limit, progress=progress, actuator=case.actuator,
                 disturbance=case.disturbance,
                 noise=case.sensor.draw(case.sim.n_steps + 1) if case.sensor.active else None, stop=stop)
    if engine == "compiled":
        # a planar summary takes the planned end-effector speed's range the loop accumulates as it runs
        result = simulate_compiled(*args, **extra, workspace=workspace, copy=False,
                                   ee_speed_range=not isinstance(case.robot, SpatialChain), plan_cache=plan_cache)
    else:
        result = simulate(*args, **extra)
    summarizer = spatial_output.summarize if isinstance(case.robot, SpatialChain) else summarize
    summary = summarizer(robot, result, case.metrics.settle_after, u_max=case.actuator.u_max)
    if isinstance(case.robot, SpatialChain):
        summary["engine"] = engine  # the loop that ran it (see compiled_runs_spatial)
    if engine != case.sim.engine:
        summary.setdefault("notes", {})["engine"] = (
            "sim.engine = 'compiled', but this build's compiled loop has no spatial chains of "
            f"{robot.n_joints} joints; the reference loop ran it")
    summary["controller_type"] = case.controller_type
    summary["model_matches_plant"] = case.model_matches_plant
    summary["model_relative_difference"] = (spatial_relative_difference(case.model, case.robot)
                                            if isinstance(case.robot, SpatialChain) else
                                            relative_difference(case.model, case.robot))
    summary["planner_mode"] = case.planner.mode
    capture = isinstance(planner, (CapturePlanner, SpatialCapturePlanner))
    summary["planner_attitude_row"] = planner.attitude_row if capture else planner.mode
    if capture:
        cap = capture_summary(robot, planner, result, warn=warn, position_tolerance=case.target.position_tolerance,
                              speed_tolerance=case.target.speed_tolerance)
        notes = cap.pop("notes", {})
        summary.update(cap)
        if notes:
            summary["notes"] = {**summary.get("notes", {}), **notes}
        miss = capture_miss(summary)
        if miss is not None and summary["status"] == "ok":  # a run that diverged keeps that status
            summary["status"] = "missed"
            summary["status_message"] = miss
        return CaseRun(case, robot, result, summary, planner)
    # vector-norm check of the plan, eq. (15); warns when exceeded
    accel = summary["plan_max_joint_accel_deg_s2"]
    summary["plan_accel_within_limit"] = None if accel is None else planner.check_accel(np.array(accel), warn=warn)
    return CaseRun(case, robot, result, summary, planner)


def describe(case: CaseConfig, summary: dict | None = None) -> str:
    """What a case is, in words, for figure titles (``[output] title`` when set).

    Parameters
    ----------
    case : CaseConfig
    summary : dict, optional
        The case's summary once it ran: "saturated" is said only when some
        sample was at ``actuator.u_max`` (a ``saturation_fraction`` above 0);
        a bound the commands never reached, or no summary, says nothing of it.
    """
    if case.output.title:
        return case.output.title
    g, kind = case.controller, case.controller_type
    if kind == "nftsm":
        eps = sorted(set(g.epsilon))
        rate = f"{eps[0]:g}" if len(eps) == 1 else f"{eps[0]:g}..{eps[-1]:g}"
        law = f"NFTSM + ADC (ε = {rate})" if g.adc else "NFTSM, no dead-zone compensation"
        if g.adc and g.boundary_layer > 0:
            law += f", boundary layer φ = {g.boundary_layer:g}"
    elif kind == "python":
        law = f"user controller {g.spec.split(':')[1]}"
    else:
        name = "computed torque" if kind == "computed_torque" else "linear SMC"
        inverse = {"none": "no dead-zone inverse", "switching": "switching dead-zone inverse",
                   "smooth": f"smooth dead-zone inverse (w = {g.width:g})"}[g.dz_inverse]
        law = f"{name}, {inverse}" + (" (adapted)" if g.adapt and g.dz_inverse != "none" else "")
    if case.planner.mode == CAPTURE_MODE:
        rows = "exact attitude rows" if isinstance(case.robot, SpatialChain) else f"{case.planner.attitude_row} attitude row"
        parts = [law, f"capture planner ({rows})"]
    else:
        parts = [law, f"{case.planner.mode} RNS planner"]
    if isinstance(case.robot, SpatialChain):
        parts.append(f"spatial {case.robot.n_links}-DoF arm")
    elif case.robot.n_links != 3:
        parts.append(f"{case.robot.n_links}-link arm")
    if not case.model_matches_plant:
        parts.append("model ≠ plant")
    if case.actuator.limited and summary is not None and any((f or 0.0) > 0.0 for f in
                                                             summary.get("saturation_fraction") or ()):
        parts.append("saturated")
    if case.sensor.active:
        parts.append(f"sensor noise (seed {case.sensor.seed})")
    if case.disturbance.active:
        parts.append("joint disturbance")
    return ", ".join(parts)


def timeseries_table(res: SimResult, robot: Robot, planner=None) -> np.ndarray:
    """Rows of ``timeseries_<case>.csv`` in :func:`result_columns` order.

    Parameters
    ----------
    res : SimResult
    robot : Robot
        The plant (for the end effector's position and velocity).
    planner : CapturePlanner, optional
        With one, the :data:`CAPTURE_COLUMNS` are appended (after the law's
        parts when the law records them).
    """
    from .metrics import end_effector_motion

    if spatial_output.is_spatial_result(res):
        return spatial_output.timeseries_table(res, robot, has_parts(res),
                                               planner if isinstance(planner, SpatialCapturePlanner) else None)
    ee, vee = end_effector_motion(robot, res.q, res.qd)
    cols = [res.t, res.q, res.qd, res.q_md, res.qd_md, res.qdd_md, res.u, res.tau, res.delta_hat, res.momentum,
            res.energy, ee, vee]
    if res.q_meas is not None:
        cols += [res.q_meas, res.qd_meas]
    if has_parts(res):
        cols += [res.parts[:, i, :] for i in range(4)]
    if isinstance(planner, CapturePlanner):
        pg = planner.target.grasp(res.t)[0]
        pd = planner.target.desired(res.t, planner.d0)[0]
        cols += [pg, pd, res.sigma_min, res.damping]
    return np.column_stack(cols)


def to_dataframe(run: CaseRun):
    """The time series of a finished case as a pandas DataFrame.

    Parameters
    ----------
    run : CaseRun
        From :func:`run_case`.

    Returns
    -------
    pandas.DataFrame
        One row per recorded step, the columns of ``timeseries_<case>.csv``
        (:func:`result_columns`), the same numbers.

    Raises
    ------
    ImportError
        pandas is not installed (it is not a dependency of spacerobot:
        ``pip install pandas`` or ``pip install 'spacerobot[pandas]'``).
    """
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("to_dataframe needs pandas, which spacerobot does not install: "
                          "pip install pandas (or pip install 'spacerobot[pandas]')") from None
    return pd.DataFrame(timeseries_table(run.result, run.robot, run.planner),
                        columns=result_columns(run.result, run.planner))


def has_parts(res: SimResult) -> bool:
    """The run recorded the law's u_eq, u_sw, s, sigma (a built-in law)."""
    return res.parts is not None and res.parts.size > 0 and bool(np.isfinite(res.parts).all())
