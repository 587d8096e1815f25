"""Classical fixed-step Runge-Kutta 4 (theory.md §1)."""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..model.spatial_robot import motion_cross


# Butcher tableau of classical RK4: nodes C, coupling A (sub-diagonal), weights W.
RK4_C = (0.0, 0.5, 0.5, 1.0)
RK4_A = ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0))
RK4_W = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)


def rk4_step(f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray, h: float) -> np.ndarray:
    """Advance ``x' = f(t, x)`` by one classical RK4 step.

    Parameters
    ----------
    f : callable ``f(t, x) -> ndarray``
        Right-hand side; must not keep references to its ``x`` argument.
    t : float
        Time at the start of the step [s].
    x : ndarray, shape (n,)
        State at ``t``.
    h : float
        Step [s], > 0.

    Returns
    -------
    ndarray, shape (n,)
        State at ``t + h``; error O(h^5) per step, O(h^4) global.
    """
    k = []
    for c, a in zip(RK4_C, RK4_A):
        xi = x.copy()
        for aj, kj in zip(a, k):
            if aj:
                xi += (h * aj) * kj
        k.append(f(t + c * h, xi))
    out = x.copy()
    for w, kj in zip(RK4_W, k):
        out += (h * w) * kj
    return out


def integrate_fixed(
    f: Callable[[float, np.ndarray], np.ndarray], x0: np.ndarray, h: float, n_steps: int
) -> np.ndarray:
    """Integrate with :func:`rk4_step` and record every step.

    Parameters
    ----------
    f : callable ``f(t, x) -> ndarray``
    x0 : ndarray, shape (n,)
    h : float
        Step [s], > 0.
    n_steps : int
        Number of steps, >= 0.

    Returns
    -------
    ndarray, shape (n_steps + 1, n)
        ``x(t_k)`` for ``t_k = k h``.
    """
    if not h > 0:
        raise ValueError(f"h must be > 0, got {h}")
    if int(n_steps) != n_steps or n_steps < 0:
        raise ValueError(f"n_steps must be a non-negative integer, got {n_steps}")
    xs = np.empty((int(n_steps) + 1, np.size(x0)))
    xs[0] = x0
    for k in range(int(n_steps)):
        xs[k + 1] = rk4_step(f, k * h, xs[k], h)
    return xs


def lie_rk4_step(f, t: float, q: np.ndarray, v: np.ndarray, h: float, integrate):
    """One Runge-Kutta-Munthe-Kaas step of order 4 on SE(3) x R^n (theory.md §10.7).

    Each stage's configuration is the step's ``q`` composed with ``exp`` of
    the stage increment ``Omega_i = h sum_j a_ij K_j`` (``integrate(q, Omega_i)``),
    where, for the body velocity (``q^-1 dq/dt = v``, so ``v = dexp_{-Omega}(dOmega/dt)``),
    ``K_j = dexp^-1_{-Omega_j}(v_j) = v_j + 1/2 [Omega_j, v_j] + 1/12 [Omega_j, [Omega_j, v_j]]``
    on the base twist (the truncation that keeps order 4; the joints are
    Euclidean); velocities are stepped as classical RK4 with the same tableau
    (this module's tableau).

    Parameters
    ----------
    f : callable ``f(t, q, v) -> dv/dt``
    t : float, [s]
    q : ndarray, shape (n_q,)
        ``[r0, quat (x, y, z, w), th]``.
    v : ndarray, shape (n_v,)
        ``[v_b, w_b (base frame), dth]``.
    h : float, [s]
    integrate : callable ``integrate(q, dv) -> q``
        The exponential map, e.g. :meth:`~spacerobot.model.spatial_robot.SpatialRobot.integrate` (or
        ``pinocchio.integrate`` for a reference run).

    Returns
    -------
    q, v : ndarray
        At ``t + h``.
    """
    zero = np.zeros(np.size(v))
    K, A = [], []
    for c, a in zip(RK4_C, RK4_A):
        omega = sum((h * aj * Kj for aj, Kj in zip(a, K) if aj), zero)
        vi = v + sum((h * aj * Aj for aj, Aj in zip(a, A) if aj), zero)
        qi = integrate(q, omega) if c else q
        A.append(f(t + c * h, qi, vi))
        k = np.array(vi, dtype=float)
        if c:
            b1 = motion_cross(omega[:6], vi[:6])
            k[:6] += 0.5 * b1 + motion_cross(omega[:6], b1) / 12.0
        K.append(k)
    omega = sum(h * w * Kj for w, Kj in zip(RK4_W, K))
    return integrate(q, omega), v + sum(h * w * Aj for w, Aj in zip(RK4_W, A))
