"""Joint limits: angle and rate bounds of the plan and of the run (docs/theory.md §7, eqs. (56)-(57)).

A joint i has ``lower_i < th_i < upper_i`` and ``|thd_i| <= velocity_i``
(:class:`~spacerobot.model.params.RobotParams` ``joint_lower``, ``joint_upper``,
``joint_velocity``; from a URDF's ``<limit>``).  The same test,
:func:`first_violation`, judges

- the plan before a run (``q_md``, ``qd_md``): a plan that leaves the limits is
  bad input (:func:`plan_violation`, exit 2), and
- the plant after each step of either loop (``q_m``, ``qd_m``):
  :func:`spacerobot.sim.reference.result_from_records` ends the result at the first
  sample outside them with status ``"limit"`` (exit 5).

Both loops record their rows and hand them to that one function, so the
compiled engine and the reference loop cannot judge differently.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.params import RobotParams


@dataclass(frozen=True)
class Violation:
    """The first sample outside a joint limit.

    Attributes
    ----------
    row : int
        Index of the sample (``t = row h``).
    joint : int
        1-based joint number (``th<joint>``).
    kind : {"lower", "upper", "velocity"}
    value : float
        The angle [rad] or rate [rad/s] found.
    bound : float
        The limit it crossed (for ``velocity``, ``joint_velocity``).
    """

    row: int
    joint: int
    kind: str
    value: float
    bound: float

    def describe(self, t: float, what: str = "joint") -> str:
        """One line: ``joint 2 (th2) reaches 1.6 rad at t = 12.3 s, above its upper limit 1.5 rad``."""
        if self.kind == "velocity":
            return (f"{what} {self.joint} (dth{self.joint}) moves at {self.value:.6g} rad/s at t = {t:.6g} s, "
                    f"faster than its velocity limit {self.bound:.6g} rad/s")
        side = "below its lower" if self.kind == "lower" else "above its upper"
        return f"{what} {self.joint} (th{self.joint}) reaches {self.value:.6g} rad at t = {t:.6g} s, {side} limit {self.bound:.6g} rad"

    def record(self, t: float) -> dict:
        """The ``limit_values`` record of ``summary.json`` (strict-JSON ready)."""
        return {"joint": self.joint, "kind": self.kind, "value": float(self.value), "bound": float(self.bound),
                "t_s": float(t)}


def first_violation(angles: np.ndarray, rates: np.ndarray, params: RobotParams) -> Violation | None:
    """The first row where a joint is outside its limits, eqs. (56)-(57).

    Parameters
    ----------
    angles : ndarray, shape (m, n), [rad]
        Joint angles ``th_1..th_n`` per sample.
    rates : ndarray, shape (m, n), [rad/s]
        Joint rates per sample.
    params : RobotParams or SpatialParams
        Its ``joint_lower``, ``joint_upper`` and ``joint_velocity``.

    Returns
    -------
    Violation or None
        At the earliest row; within a row, the lowest joint, the angle before
        the rate.  ``None`` when every sample is within (a sample on a bound
        is within: ``lower <= th <= upper``, ``|thd| <= velocity``).
    """
    if not params.has_motion_limits or len(angles) == 0:
        return None
    lower, upper = np.asarray(params.joint_lower), np.asarray(params.joint_upper)
    vmax = np.asarray(params.joint_velocity)
    angles, rates = np.asarray(angles, float), np.asarray(rates, float)
    below, above, fast = angles < lower, angles > upper, np.abs(rates) > vmax
    bad = (below | above | fast).any(axis=1)
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    for j in range(angles.shape[1]):
        if below[k, j]:
            return Violation(k, j + 1, "lower", float(angles[k, j]), float(lower[j]))
        if above[k, j]:
            return Violation(k, j + 1, "upper", float(angles[k, j]), float(upper[j]))
        if fast[k, j]:
            return Violation(k, j + 1, "velocity", float(rates[k, j]), float(vmax[j]))
    raise AssertionError("unreachable")  # pragma: no cover


def plan_rows(planner, q0, params: RobotParams, h: float, n_steps: int, compiled: bool = True):
    """The plan ``(q_md, qd_md)`` of a run, shape (n_steps + 1, n) each, computed before the run.

    The planner's state does not depend on the plant (it integrates its own
    ``q_md``), so the plan of a run is known before it.

    - ``compiled`` and a built-in planner: the compiled loop runs the planner
      against a plant that no torque reaches (a stand-in law behind a dead
      zone of width 1e300), so the plant stays at rest and the recorded plan
      is, bit for bit, the plan the compiled run of the case will follow;
    - otherwise the planner is integrated by RK4 in Python, as the reference
      loop does.

    Parameters
    ----------
    planner : Planner
    q0 : array_like, shape (3 + n,) or (7 + n,)
        Initial configuration, planar or spatial (the plan starts at its joints).
    params : RobotParams or SpatialParams
        The plant's parameters.
    h : float, [s]
    n_steps : int
    compiled : bool
    """
    from .rk4 import rk4_step

    q0 = np.asarray(q0, float)
    n = params.n_links
    spatial = not isinstance(params, RobotParams)  # SpatialParams: q0 = [r0, quat, th], qd0 = [v_b, w_b, thd]
    base_q, base_v = (7, 6) if spatial else (3, 3)
    if compiled:
        from dataclasses import replace

        from ..plan.capture import CapturePlanner, SpatialCapturePlanner
        from ..control.laws import BaselineController, ComputedTorqueGains
        from ..control.deadzone import DeadZone
        from ..model.robot import Robot
        from .engine import simulate_compiled
        from ..plan.rns import RNSPlanner

        from . import _engine

        if isinstance(planner, (RNSPlanner, CapturePlanner, SpatialCapturePlanner)) and _engine.supported(n, spatial):
            free = replace(params, joint_lower=None, joint_upper=None, joint_velocity=None)  # no limit ends it
            plant = Robot(free)
            ones = (1.0,) * n
            law = BaselineController(plant, ComputedTorqueGains(kp=ones, kd=ones, lam=ones, delta_hat0=(0.0,) * n,
                                                                dz_inverse="none"), ones)
            wall = DeadZone(k=ones, d_plus=(1e300,) * n, d_minus=(-1e300,) * n)
            res = simulate_compiled(plant, wall, planner, law, q0, np.zeros(base_v + n), h, n_steps)
            if res.status == "ok" and res.t.size == n_steps + 1:
                return res.q_md, res.qd_md
    z = planner.initial_state(q0[base_q:])
    angles, rates = np.empty((n_steps + 1, n)), np.empty((n_steps + 1, n))
    for k in range(n_steps + 1):
        ref = planner.reference(k * h, z)
        angles[k], rates[k] = ref.q_md, ref.qd_md
        if k < n_steps:
            z = rk4_step(planner.derivative, k * h, z, h)
    return angles, rates


def plan_violation(planner, q0, params: RobotParams, h: float, n_steps: int, compiled: bool = True) -> str | None:
    """Why the plan leaves the joint limits, or ``None`` (the plan of :func:`plan_rows`, eqs. (56)-(57)).

    Parameters
    ----------
    planner : Planner
        ``initial_state``, ``derivative`` and ``reference`` (RNS or capture).
    q0 : array_like, shape (3 + n,) or (7 + n,)
    params : RobotParams or SpatialParams
    h : float, [s]
    n_steps : int
    compiled : bool
        Use the compiled loop's planner (the run's engine is compiled).

    Returns
    -------
    str or None
        ``the plan: joint 2 (th2) reaches ... rad at t = ... s, above its upper limit ... rad``.
    """
    if not params.has_motion_limits:
        return None
    angles, rates = plan_rows(planner, q0, params, h, n_steps, compiled)
    v = first_violation(angles, rates, params)
    return None if v is None else "the plan: " + v.describe(v.row * h)
