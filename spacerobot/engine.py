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
from .sim import DEFAULT_RATE_LIMIT, SimResult, result_from_records

Workspace = _engine.Workspace


def case_struct(robot: Robot, deadzone: DeadZone, planner: RNSPlanner, controller: NFTSMController, h, n_steps, rate_limit) -> dict:
    """The fields of the C ``sr_case_t`` for one run."""
    if not isinstance(planner, RNSPlanner) or not isinstance(controller, NFTSMController):
        raise ValueError(
            "the compiled engine runs only the built-in RNSPlanner and NFTSMController; "
            "use spacerobot.sim.simulate (engine = 'python') for custom ones"
        )
    if not _engine.supported(robot.n_joints):
        raise ValueError(f"the compiled engine is not built for {robot.n_joints} links (at most {_engine.MAX_LINKS})")
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    g = controller.gains
    return {
        "n_links": robot.n_joints,
        "p": robot.p.tolist(),
        "p_model": controller.robot.p.tolist(),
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
    ws = Workspace(int(n_steps), robot.n_joints) if workspace is None else workspace
    q0 = np.ascontiguousarray(q0, dtype=float)
    qd0 = np.ascontiguousarray(qd0, dtype=float)
    wall0 = time.perf_counter()
    rows, fault = _engine.run(case, q0, qd0, ws)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(max(rows - 1, 0))
    return result_from_records(
        h, rows, fault, rate_limit, wall,
        q=ws.q, qd=ws.qd, q_md=ws.q_md, qd_md=ws.qd_md, qdd_md=ws.qdd_md, u=ws.u, tau=ws.tau,
        delta_hat=ws.delta_hat, momentum=ws.momentum[:, :3], energy=ws.momentum[:, 3], joint_work=ws.joint_work,
    )
