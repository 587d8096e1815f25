"""Closed-loop simulation: planner, ZOH controller, dead zone and the RK4 plant.

Per step ``k`` (paper.md §8.1-8.2)::

    ref_k            = planner.reference(t_k, z_p,k)
    u_k, z_c,k+1     = controller(t_k, q_k, qd_k, ref_k, z_c,k, h)      (zero-order hold)
    tau_k            = DZ(u_k)                                          eq. (2)
    x_k+1            = RK4(x' = [qd; D^-1([0; tau_k] - h)], x_k, h)     eq. (5)
    z_p,k+1          = RK4(z_p' = planner.derivative, z_p,k, h)

This is the readable reference implementation; it accepts any planner and
controller that follow :mod:`spacerobot.protocols`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .deadzone import DeadZone
from .dynamics import N_BASE, Robot, accelerations
from .integrate import rk4_step
from .protocols import Controller, Planner

DEFAULT_RATE_LIMIT = 1e3
"""A state rate above this (m/s or rad/s) counts as divergence."""


@dataclass
class SimResult:
    """Time series of one closed-loop run, one row per recorded step.

    Attributes
    ----------
    t : ndarray, shape (n,), [s]
    q, qd : ndarray, shape (n, 6)
        Plant state ``[x0, y0, th0, th1, th2, th3]`` and its rates.
    q_md, qd_md, qdd_md : ndarray, shape (n, 3)
        Planned joint angles, rates and accelerations.
    u, tau : ndarray, shape (n, 3), [N m]
        Commanded input and delivered (dead-zone) torque held over
        ``[t_k, t_k + h)``; the last row is what would be applied at ``t_n``.
    delta_hat : ndarray, shape (n, 3), [N m]
        Controller state (first three entries), the ADC estimate.
    momentum : ndarray, shape (n, 3)
        ``[p_x, p_y, L]``.
    energy : ndarray, shape (n,), [J]
    joint_work : ndarray, shape (n,), [J]
        ``sum_k tau_k . (q_m,k+1 - q_m,k)``, the work of the held torques.
    status : {"ok", "diverged"}
    diverged_at : float or None
    diverged_values : dict
    wall_s : float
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
    status: str = "ok"
    diverged_at: float | None = None
    diverged_values: dict = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def steps(self) -> int:
        """Number of completed integration steps."""
        return self.t.size - 1


def plant_rhs(robot: Robot) -> Callable:
    """``f(t, x, tau)`` for ``x = [q; qd]``, eq. (5), with preallocated kernel buffers."""
    n = robot.n_q
    D, hv = np.empty(n * n), np.empty(n)

    def f(t, x, tau):
        q, qd = x[:n], x[n:]
        robot.kernels.mass_bias(np.ascontiguousarray(q), np.ascontiguousarray(qd), robot.p, D, hv)
        return np.concatenate([qd, accelerations(D.reshape(n, n), hv, tau)])

    return f


def describe_divergence(x: np.ndarray, rate_limit: float, n: int) -> dict:
    """What is wrong with state ``x = [q; qd]`` (``n = len(q)``); empty if nothing."""
    bad = {}
    if not np.all(np.isfinite(x)):
        bad["non_finite"] = [int(i) for i in np.flatnonzero(~np.isfinite(x))]
    elif np.abs(x[n:]).max() > rate_limit:
        bad["rate_above_limit"] = float(np.abs(x[n:]).max())
    if bad:
        bad["state"] = [float(v) for v in x]
    return bad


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
) -> SimResult:
    """Run the closed loop for ``n_steps`` steps of ``h`` from ``(q0, qd0)``.

    Parameters
    ----------
    robot : Robot
        The plant.
    deadzone : DeadZone
        Actuator between the controller's ``u`` and the plant's ``tau``.
    planner : Planner
    controller : Controller
    q0, qd0 : array_like, shape (6,)
    h : float
        Step [s], > 0.
    n_steps : int
        Number of steps.
    rate_limit : float
        Divergence threshold on ``|qd|``.
    progress : callable, optional
        Called with the number of steps done, every 100 steps.

    Returns
    -------
    SimResult
        Truncated at the last finite state if the run diverges.
    """
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    n = robot.n_q
    rows = int(n_steps) + 1
    rec = {name: np.full((rows, 3), np.nan) for name in ("q_md", "qd_md", "qdd_md", "u", "tau", "delta_hat")}
    x_rec = np.empty((rows, 2 * n))
    mom = np.empty((rows, 4))
    work = np.zeros(rows)
    f = plant_rhs(robot)

    x = np.concatenate([np.asarray(q0, float), np.asarray(qd0, float)])
    z_p = planner.initial_state(x[N_BASE:n])
    z_c = controller.initial_state()
    status, t_bad, bad = "ok", None, {}
    wall0 = time.perf_counter()
    last = rows - 1
    for k in range(rows):
        t = k * h
        x_rec[k] = x
        robot.kernels.momentum_energy(x[:n], x[n:], robot.p, mom[k])
        ref = planner.reference(t, z_p)
        u, z_c_next = controller(t, x[:n], x[n:], ref, z_c, h)
        tau = deadzone(u)
        rec["q_md"][k], rec["qd_md"][k], rec["qdd_md"][k] = ref.q_md, ref.qd_md, ref.qdd_md
        rec["u"][k], rec["tau"][k], rec["delta_hat"][k, : min(3, z_c.size)] = u, tau, z_c[:3]
        if k == last:
            break
        x_next = rk4_step(lambda tt, xx: f(tt, xx, tau), t, x, h)
        bad = describe_divergence(x_next, rate_limit, n)
        if bad:
            status, t_bad, last = "diverged", t + h, k
            break
        work[k + 1] = work[k] + tau @ (x_next[N_BASE:n] - x[N_BASE:n])
        z_p = rk4_step(planner.derivative, t, z_p, h)
        x, z_c = x_next, z_c_next
        if progress is not None and (k + 1) % 100 == 0:
            progress(k + 1)
    wall = time.perf_counter() - wall0
    m = last + 1
    return SimResult(
        t=np.arange(m) * h,
        q=x_rec[:m, :n].copy(),
        qd=x_rec[:m, n:].copy(),
        **{name: v[:m].copy() for name, v in rec.items()},
        momentum=mom[:m, :3].copy(),
        energy=mom[:m, 3].copy(),
        joint_work=work[:m].copy(),
        status=status,
        diverged_at=t_bad,
        diverged_values=bad,
        wall_s=wall,
    )
