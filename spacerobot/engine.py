"""The compiled closed loop: the built-in planner and controller in C, GIL released.

:func:`simulate_compiled` has the signature and result of
:func:`spacerobot.sim.simulate` and reproduces it step for step (a test holds
them to 1e-9 over the 66 s paper case); it accepts only the built-in
:class:`~spacerobot.planner.RNSPlanner` and
:class:`~spacerobot.controller.NFTSMController`.  User-supplied Python
planners or controllers run on the reference loop in :mod:`spacerobot.sim`.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from . import _engine
from .controller import NFTSMController
from .deadzone import DeadZone
from .dynamics import Robot
from .planner import RNSPlanner
from .sim import DEFAULT_RATE_LIMIT, SimResult, describe_divergence

Workspace = _engine.Workspace


def case_struct(robot: Robot, deadzone: DeadZone, planner: RNSPlanner, controller: NFTSMController, h, n_steps, rate_limit) -> dict:
    """The fields of the C ``sr_case_t`` for one run."""
    if not isinstance(planner, RNSPlanner) or not isinstance(controller, NFTSMController):
        raise ValueError(
            "the compiled engine runs only the built-in RNSPlanner and NFTSMController; "
            "use spacerobot.sim.simulate (engine = 'python') for custom ones"
        )
    if robot.n_joints != 3:
        raise ValueError(f"the compiled engine is built for 3 joints, robot has {robot.n_joints}")
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    g = controller.gains
    return {
        "p": robot.p.tolist(),
        "dz_k": list(deadzone.k),
        "dz_plus": list(deadzone.d_plus),
        "dz_minus": list(deadzone.d_minus),
        "planner_exact": planner.mode == "exact",
        "xi": planner.xi.tolist(),
        "alpha": list(g.alpha),
        "beta": list(g.beta),
        "gamma1": g.gamma1,
        "gamma2": g.gamma2,
        "mu1": list(g.mu1),
        "mu2": list(g.mu2),
        "r1": g.r1,
        "r2": g.r2,
        "epsilon": g.epsilon,
        "delta_hat0": list(g.delta_hat0),
        "adc": bool(g.adc),
        "boundary_layer": g.boundary_layer,
        "k_ctrl": controller.k.tolist(),
        "h": float(h),
        "rate_limit": float(rate_limit),
        "n_steps": int(n_steps),
    }


def simulate_compiled(
    robot: Robot,
    deadzone: DeadZone,
    planner: RNSPlanner,
    controller: NFTSMController,
    q0,
    qd0,
    h: float,
    n_steps: int,
    rate_limit: float = DEFAULT_RATE_LIMIT,
    progress: Callable[[int], None] | None = None,
    workspace: Workspace | None = None,
) -> SimResult:
    """Run the closed loop in C; same arguments and result as :func:`spacerobot.sim.simulate`.

    Parameters
    ----------
    workspace : Workspace, optional
        Preallocated buffers to reuse across runs (at least ``n_steps``).
        The returned arrays are copies, never views of it.
    """
    case = case_struct(robot, deadzone, planner, controller, h, n_steps, rate_limit)
    ws = Workspace(int(n_steps)) if workspace is None else workspace
    q0 = np.ascontiguousarray(q0, dtype=float)
    qd0 = np.ascontiguousarray(qd0, dtype=float)
    wall0 = time.perf_counter()
    rows, status, bad = _engine.run(case, q0, qd0, ws)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(rows - 1)
    diverged = status != 0
    bad_info = describe_divergence(bad, rate_limit, robot.n_q) if diverged else {}
    m = rows
    return SimResult(
        t=np.arange(m) * h,
        q=ws.q[:m].copy(),
        qd=ws.qd[:m].copy(),
        q_md=ws.q_md[:m].copy(),
        qd_md=ws.qd_md[:m].copy(),
        qdd_md=ws.qdd_md[:m].copy(),
        u=ws.u[:m].copy(),
        tau=ws.tau[:m].copy(),
        delta_hat=ws.delta_hat[:m].copy(),
        momentum=ws.momentum[:m, :3].copy(),
        energy=ws.momentum[:m, 3].copy(),
        joint_work=ws.joint_work[:m].copy(),
        status="diverged" if diverged else "ok",
        diverged_at=m * h if diverged else None,
        diverged_values=bad_info,
        wall_s=wall,
    )
