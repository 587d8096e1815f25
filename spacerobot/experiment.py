"""From a validated :class:`~spacerobot.config.CaseConfig` to a simulated, summarized case."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .config import CaseConfig
from .controller import NFTSMController
from .dynamics import Robot
from .engine import simulate_compiled
from .metrics import summarize
from .planner import RNSPlanner
from .sim import SimResult, simulate

def timeseries_columns(n_links: int) -> list[str]:
    """Columns of ``timeseries_<case>.csv`` for a chain of ``n_links`` links."""
    j = range(1, n_links + 1)
    return (
        ["t", "x0", "y0"] + [f"th{i}" for i in range(n_links + 1)]
        + ["dx0", "dy0"] + [f"dth{i}" for i in range(n_links + 1)]
        + [f"th{i}_d" for i in j] + [f"dth{i}_d" for i in j]
        + [f"u{i}" for i in j] + [f"tau{i}" for i in j] + [f"dhat{i}" for i in j]
        + ["px", "py", "L", "T"]
    )


TIMESERIES_COLUMNS = timeseries_columns(3)
"""The paper robot's columns."""


@dataclass
class CaseRun:
    """A finished case: its objects, time series and summary record."""

    case: CaseConfig
    robot: Robot
    result: SimResult
    summary: dict


def build(case: CaseConfig):
    """The plant, dead zone, planner and controller of a case.

    Returns
    -------
    robot : Robot
        The plant.
    deadzone : DeadZone
    planner : RNSPlanner
    controller : NFTSMController
        Its model is ``[controller.model]`` (the plant itself when that matches).
    """
    robot = Robot(case.robot)
    planner = RNSPlanner(robot, np.array(case.planner.xi), case.planner.mode, case.planner.accel_limit_deg_s2)
    model = robot if case.model_matches_plant else Robot(case.controller_model)
    controller = NFTSMController(model, case.controller, case.deadzone.k)
    return robot, case.deadzone, planner, controller


def run_case(case: CaseConfig, progress: Callable[[int], None] | None = None, warn: bool = True) -> CaseRun:
    """Simulate one case with the engine its config names and summarize it.

    Parameters
    ----------
    case : CaseConfig
    progress : callable, optional
        Called with the number of steps done.
    warn : bool
        Warn (``UserWarning``) when the plan breaks the eq. (15) limit; the
        result is in ``summary["plan_accel_within_limit"]`` either way.
    """
    robot, deadzone, planner, controller = build(case)
    args = (robot, deadzone, planner, controller, case.initial.q, case.initial.qd, case.sim.h, case.sim.n_steps)
    if case.sim.engine == "compiled":
        result = simulate_compiled(*args, rate_limit=case.sim.rate_limit, progress=progress)
    else:
        result = simulate(*args, rate_limit=case.sim.rate_limit, progress=progress)
    summary = summarize(robot, result)
    summary["model_matches_plant"] = case.model_matches_plant
    # vector-norm check of the plan, eq. (15); warns when exceeded
    accel = summary["plan_max_joint_accel_deg_s2"]
    summary["plan_accel_within_limit"] = None if accel is None else planner.check_accel(np.array(accel), warn=warn)
    return CaseRun(case, robot, result, summary)


def describe(case: CaseConfig) -> str:
    """What a case is, in words, for figure titles (``[output] title`` when set)."""
    if case.output.title:
        return case.output.title
    g = case.controller
    law = f"NFTSM + ADC (ε = {g.epsilon:g})" if g.adc else "NFTSM, no dead-zone compensation"
    if g.adc and g.boundary_layer > 0:
        law += f", boundary layer φ = {g.boundary_layer:g}"
    parts = [law, f"{case.planner.mode} RNS planner"]
    if case.robot.n_links != 3:
        parts.append(f"{case.robot.n_links}-link arm")
    if not case.model_matches_plant:
        parts.append("controller model ≠ plant")
    return ", ".join(parts)


def timeseries_table(res: SimResult) -> np.ndarray:
    """Rows of ``timeseries_<case>.csv`` in :func:`timeseries_columns` order."""
    return np.column_stack(
        [res.t, res.q, res.qd, res.q_md, res.qd_md, res.u, res.tau, res.delta_hat, res.momentum, res.energy]
    )
