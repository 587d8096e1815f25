"""Reactionless capture of a drifting, spinning target (theory.md §5): the readable reference.

The planner state is the planned configuration ``z = q_p = [x0, y0, th0, q_m]``
(base pose included, so the planned end effector ``p = r_E(q_p)`` and the
generalized Jacobian are evaluated where the plan is).  Zero momentum gives
(theory.md eqs. (43), (50))::

    qd_b = -G qd_m,     G = D_b^-1 D_bm                       (3 x n)
    v_E  = J* qd_m,     J* = J_m - J_b G                      (Umetani & Yoshida)
    th0_dot = -G_3 qd_m                                        (G_3: the exact RNS row)

Resolved rate (theory.md eq. (53)), with the attitude row ``g``
(``G_3``, or the paper's row 3 of D_bm) scaled to a unit row ``gh = g/|g|``::

    A qd_m = b,    A = [gh; J*],  b = [0; v],  v = pd_d + K (p_d - p)

* undamped (lambda = 0): ``qd_m`` is the solution of ``A qd_m = b`` closest
  to ``w``, the KKT system ``[I A^T; A 0] [qd_m; mu] = [w; b]``; for n = 3
  that is ``A^-1 b``, for n > 3 ``A^+ b + (I - A^+ A) w``;
* damped (lambda > 0): the attitude row is kept as an exact constraint and
  only the task rows are damped: minimize
  ``|J* qd_m - v|^2 + lambda^2 |qd_m - w|^2`` subject to ``gh qd_m = 0``.
  With ``P = I - gh^T gh`` (the projector onto ``gh qd_m = 0``) and
  ``B = J* P`` (2 x n) the minimizer is, in task-space form::

      qd_m = P w + B^T (B B^T + lambda^2 I_2)^-1 (v - B w)

  Only a 2 x 2 system is solved; its conditioning is that of ``B B^T``
  (bounded as lambda -> 0 wherever the undamped problem is regular), not the
  ``1/lambda^2`` of the joint-space normal equations ``J*^T J* + lambda^2 I``
  (n x n, rank 2) that n > 3 would give.  As lambda -> 0 it tends to the
  undamped solution (``P w + B^+ (v - B w)``), so ``qd_m`` is continuous
  where damping starts.

The secondary objective ``w = -k_null (q_m - q_m(0))`` (posture holding,
``[planner] null_gain``) acts only in the null space of A, i.e. for n > 3 (and
as the damping prior).

Damping rule (theory.md eq. (54)): with ``s`` the smallest
singular value of the row-normalised A (each row divided by its norm, theory.md
§5)::

    lambda^2 = lambda_max^2 (1 - s / s0)^2   for s < s0,   0 otherwise

a C^1 variant of Nakamura & Hanafusa's ``lambda_max^2 (1 - (s/s0)^2)``, so
``qd_m`` is C^1 and ``qdd_m`` continuous across the threshold.

``qdd_md`` is the analytic time derivative of ``qd_md`` along the plan
(implicit differentiation of the KKT system, undamped, or of the task-space
form, damped: ``Pd = -(ghd^T gh + gh^T ghd)``, ``Bd = J*d P + J* Pd``,
``y = M^-1 r`` with ``M = B B^T + lambda^2 I``, ``r = v - B w``,
``yd = M^-1 (rd - Md y)``, ``qdd_m = Pd w + P wd + Bd^T y + B^T yd``;
theory.md §5): ``dG/dth`` from the generated ``base_rows_partials`` kernel (plus the
rotation of rows 1-2 with th0), ``dJ/dt`` from the chain geometry
``dc_k/dt = -sum_{i>=k} l_i phid_i e_i`` for the column ``c_k = S (r_E - O_k)``
of angle k, and ``ds/dt = e^T (Ad_n A_n^T + A_n Ad_n^T) e / (2 s)`` for the
eigenvector e of the smallest eigenvalue of ``A_n A_n^T``.

Target (theory.md eq. (51), "Closing path")::

    p_g(t) = c0 + v_t t + R(w t) r_g
    p_d(t) = p_g(t) + (1 - s(tau)) d0,  tau = min(t / T_c, 1),
    s = 10 tau^3 - 15 tau^4 + 6 tau^5,  d0 = p(0) - p_g(0)

The compiled engine (``engine_chain.h``, ``capture_*``) implements the same
algorithm; ``tests/test_capture.py`` holds the two together on every branch.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ..model.family import family
from ..model.robot import N_BASE, Robot
from ..control.protocols import Reference

ATTITUDE_ROWS = ("exact", "paper")
MIN_CAPTURE_LINKS = 3
"""The attitude row and the two task rows of ``A qd_m = b`` need 3 joint rates: with fewer links A
(3 x n) has rank n < 3, sigma_min = 0 everywhere and no rate holds the attitude and tracks the path."""
SIGMA_FLOOR = 1e-12
"""Below this sigma_min, d sigma/dt is taken as 0 (sigma is not differentiable at 0)."""
S90 = np.array([[0.0, -1.0], [1.0, 0.0]])
"""Rotation by +90 degrees, ``dR(a)/da = S R(a)``."""


def _rot(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class Target:
    """A target drifting in a straight line and spinning about its centre (theory.md eq. (51)).

    Parameters
    ----------
    center : array_like, shape (2,), [m]
        Centre ``c0`` at t = 0.
    velocity : array_like, shape (2,), [m/s]
        Drift ``v_t`` of the centre.
    spin : float, [rad/s]
        Spin rate ``w`` about the centre.
    grasp_offset : array_like, shape (2,), [m]
        Grasp point ``r_g`` relative to the centre, in the target frame at t = 0.
    capture_time : float, [s]
        ``T_c``: the end effector reaches the grasp point with zero relative
        position, velocity and acceleration.
    """

    center: tuple = (1.0, 1.0)
    velocity: tuple = (0.0, 0.0)
    spin: float = 0.0
    grasp_offset: tuple = (0.0, 0.0)
    capture_time: float = 10.0

    def grasp(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grasp point, its velocity and acceleration at ``t``.

        Parameters
        ----------
        t : float or ndarray, shape (m,), [s]

        Returns
        -------
        p_g, pd_g, pdd_g : ndarray, shape (2,) or (m, 2)
            ``c0 + v_t t + R(w t) r_g``, ``v_t + w S R(w t) r_g`` and
            ``-w^2 R(w t) r_g`` [m, m/s, m/s^2] (theory.md eq. (51)).
        """
        t = np.asarray(t, dtype=float)
        a = self.spin * t
        c, s = np.cos(a), np.sin(a)
        rx, ry = self.grasp_offset
        r = np.stack([c * rx - s * ry, s * rx + c * ry], axis=-1)  # R(w t) r_g
        sr = np.stack([-r[..., 1], r[..., 0]], axis=-1)  # S R(w t) r_g
        c0, v = np.asarray(self.center, float), np.asarray(self.velocity, float)
        return c0 + v * t[..., None] + r, v + self.spin * sr, -self.spin**2 * r

    def desired(self, t, d0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closing path ``p_d``, ``pd_d``, ``pdd_d`` at ``t`` (theory.md eq. (52)).

        Parameters
        ----------
        t : float or ndarray, shape (m,), [s]
        d0 : array_like, shape (2,), [m]
            ``p(0) - p_g(0)``, the initial offset of the end effector.

        Returns
        -------
        p_d, pd_d, pdd_d : ndarray, shape (2,) or (m, 2)
            ``p_g + (1 - s) d0``, ``pd_g - sd d0``, ``pdd_g - sdd d0``.
        """
        t = np.asarray(t, dtype=float)
        s, sd, sdd = quintic_blend(t, self.capture_time)
        pg, vg, ag = self.grasp(t)
        d0 = np.asarray(d0, float)
        return pg + (1.0 - s)[..., None] * d0, vg - sd[..., None] * d0, ag - sdd[..., None] * d0


def quintic_blend(t, T_c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` with ``tau = min(t / T_c, 1)`` and its time derivatives.

    Parameters
    ----------
    t : float or ndarray, [s]
    T_c : float, [s]

    Returns
    -------
    s, sd, sdd : ndarray
        ``s``, ``ds/dt`` [1/s] and ``d2s/dt2`` [1/s^2]; ``s(T_c) = 1`` and
        ``sd = sdd = 0`` at and after ``T_c`` (theory.md eq. (52)).
    """
    tau = np.minimum(np.asarray(t, dtype=float) / T_c, 1.0)
    after = tau >= 1.0
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    sd = np.where(after, 0.0, 30.0 * tau**2 * (1.0 - tau) ** 2 / T_c)
    sdd = np.where(after, 0.0, 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau**2) / T_c**2)
    return s, sd, sdd


def reach_annulus(robot: Robot, q0) -> tuple[np.ndarray, float, float]:
    """Where the end effector can be with zero momentum and the base attitude held at ``th0(0)``.

    With the system centre of mass ``r_cm`` fixed (zero momentum), the tip is
    ``r_E = r_cm + sum_{i=0..n} W_i e_i`` (Vafa & Dubowsky's virtual
    manipulator), ``e_i = [cos phi_i, sin phi_i]``, ``phi_i = th0 + th1 + ... +
    th_i``, ``W_i = (l_i sum_{j<=i} m_j - m_i b_i) / M`` (b_0 = 0).  With th0
    fixed the reachable set is the annulus about ``r_cm + W_0 e_0`` with outer
    radius ``sum_{i>=1} |W_i|`` and inner radius ``max(0, 2 max|W_i| - sum|W_i|)``.

    Parameters
    ----------
    robot : Robot
    q0 : array_like, shape (3 + n,)
        Initial configuration (it fixes ``r_cm`` and ``th0``).

    Returns
    -------
    centre : ndarray, shape (2,), [m]
    r_in, r_out : float, [m]
    """
    n = robot.n_joints
    p = robot.p
    l, b, m = p[: n + 1], np.concatenate([[0.0], p[n + 1 : 2 * n + 1]]), p[2 * n + 1 : 3 * n + 2]
    M = m.sum()
    W = (l * np.cumsum(m) - m * b) / M
    q0 = np.asarray(q0, float)
    pts = robot.points(q0)
    r_cm = sum(m[i] * pts[f"C{i}"] for i in range(n + 1)) / M
    centre = r_cm + W[0] * np.array([math.cos(q0[2]), math.sin(q0[2])])
    W1 = np.abs(W[1:])
    return centre, float(max(0.0, 2 * W1.max() - W1.sum())), float(W1.sum())


def check_reachable(robot: Robot, target: Target, q0, T: float, h: float, margin: float = 0.0) -> str | None:
    """Why the closing path leaves the reachable annulus, or ``None`` if it stays inside.

    The path ``p_d(t)`` is sampled at every step ``t = k h`` of ``[0, T]``; a
    point farther than ``r_out - margin`` from the annulus centre (or nearer
    than ``r_in + margin``) cannot be reached with the base attitude held
    (:func:`reach_annulus`).

    Parameters
    ----------
    robot : Robot
    target : Target
    q0 : array_like, shape (3 + n,)
    T, h : float, [s]
    margin : float, [m]

    Returns
    -------
    str or None
        One line saying when and by how much the path is out of reach.

    A SpatialRobot with a :class:`SpatialTarget` is checked by
    :func:`check_reachable_spatial` (the reach ball, eq. (73)).
    """
    if family(robot).spatial:
        return check_reachable_spatial(robot, target, q0, T, h, margin)
    centre, r_in, r_out = reach_annulus(robot, q0)
    d0 = robot.end_effector(q0) - target.grasp(0.0)[0]
    t = np.arange(round(T / h) + 1) * h
    pd = target.desired(t, d0)[0]
    dist = np.linalg.norm(pd - centre, axis=1)
    out = np.flatnonzero((dist > r_out - margin) | (dist < r_in + margin))
    if out.size == 0:
        return None
    k = int(out[0])
    worst = int(np.argmax(np.maximum(dist - (r_out - margin), (r_in + margin) - dist)))
    side = "beyond the outer" if dist[worst] > r_out - margin else "inside the inner"
    return (
        f"the grasp path leaves the arm's reach at t = {t[k]:.4g} s (first of {out.size} steps); worst at "
        f"t = {t[worst]:.4g} s, {dist[worst]:.4g} m from the reach centre, {side} radius "
        f"({r_in:.4g} .. {r_out:.4g} m with the base attitude held; theory.md §5)"
    )


def damping(sigma: float, sigma0: float, lambda_max: float) -> tuple[float, float]:
    """``lambda^2`` of the damping rule and ``d(lambda^2)/d sigma``.

    ``lambda^2 = lambda_max^2 (1 - sigma/sigma0)^2`` below ``sigma0``, else 0
    (C^1 at ``sigma0``; theory.md eq. (54)).

    Parameters
    ----------
    sigma : float
        Smallest singular value of the row-normalised ``[g; J*]``.
    sigma0 : float
        Threshold; 0 disables damping.
    lambda_max : float, [m]

    Returns
    -------
    lam2 : float, [m^2]
    dlam2_dsigma : float, [m^2]
    """
    if not sigma < sigma0:
        return 0.0, 0.0
    r = 1.0 - sigma / sigma0
    return lambda_max**2 * r * r, -2.0 * lambda_max**2 * r / sigma0


@dataclass(frozen=True)
class CaptureReference(Reference):
    """A :class:`~spacerobot.control.protocols.Reference` with the capture planner's diagnostics.

    Attributes
    ----------
    sigma_min : float
        Smallest singular value of the row-normalised ``[g; J*]``.
    damping : float, [m]
        ``lambda`` used (0: undamped).
    """

    sigma_min: float = math.nan
    damping: float = math.nan


@dataclass
class CapturePlanner:
    """Reactionless resolved-rate capture planner (theory.md §5); see the module docstring.

    Parameters
    ----------
    robot : Robot
    target : Target
    q0 : array_like, shape (3 + n,)
        Initial configuration; the plan starts there (its base pose included).
    gain : float, [1/s]
        ``K`` of ``v = pd_d + K (p_d - p)``.
    attitude_row : {"exact", "paper"}
        ``g = G_3`` (row 3 of D_b^-1 D_bm) or the paper's row 3 of D_bm.
    damping_threshold : float
        ``s0`` of the damping rule (row-normalised singular value); 0 disables it.
    damping_max : float, [m]
        ``lambda_max``.
    null_gain : float, [1/s]
        ``k_null`` of the secondary objective ``w = -k_null (q_m - q_m(0))``.
    """

    robot: Robot
    target: Target
    q0: np.ndarray
    gain: float = 1.0
    attitude_row: str = "exact"
    damping_threshold: float = 0.05
    damping_max: float = 0.05
    null_gain: float = 0.0
    d0: np.ndarray = field(init=False)

    def __post_init__(self):
        if self.attitude_row not in ATTITUDE_ROWS:
            raise ValueError(f"attitude_row: must be one of {ATTITUDE_ROWS}, got {self.attitude_row!r}")
        if self.robot.n_joints < MIN_CAPTURE_LINKS:
            raise ValueError(f"robot: the capture planner needs an arm of at least {MIN_CAPTURE_LINKS} links "
                             f"(3 rows of [g; J*] qd_m = [0; v]), got {self.robot.n_joints}")
        self.q0 = np.array(self.q0, dtype=float)
        self.d0 = self.robot.end_effector(self.q0) - self.target.grasp(0.0)[0]
        n = self.robot.n_joints
        self._l = self.robot.p[: n + 1].copy()

    # ------------------------------------------------------------ geometry
    def _G(self, q: np.ndarray, partials: bool):
        """``G = D_b^-1 D_bm`` at ``q`` and, if asked, ``dG/dth_k`` for k = 0..n, and the paper row."""
        n, nq = self.robot.n_joints, self.robot.n_q
        Dr = np.empty(3 * nq)
        self.robot.kernels.base_rows(q, self.robot.p, Dr)  # rows 1-3 of D at th0 = 0
        Dr = Dr.reshape(3, nq)
        c = cho_factor(Dr[:, :3], check_finite=False)
        G0 = cho_solve(c, Dr[:, 3:], check_finite=False)
        R = np.eye(3)
        R[:2, :2] = _rot(q[2])  # rows 1-2 (linear) rotate with th0, row 3 is invariant
        G = R @ G0
        if not partials:
            return G, None, Dr[2, 3:].copy(), None
        dDr = np.empty(n * 3 * nq)
        self.robot.kernels.base_rows_partials(q, self.robot.p, dDr)
        dDr = dDr.reshape(n, 3, nq)
        dG = np.empty((n + 1, 3, n))
        dG[0] = 0.0
        dG[0, :2] = S90 @ G[:2]  # d/dth0 of R(th0) G0_12
        for j in range(n):  # dG0/dth_j = D_b^-1 (dD_bm - dD_b G0)
            dG[j + 1] = R @ cho_solve(c, dDr[j, :, 3:] - dDr[j, :, :3] @ G0, check_finite=False)
        return G, dG, Dr[2, 3:].copy(), dDr[:, 2, 3:].copy()

    def _jacobian_rate(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """``dJ/dt`` (2, n_q) along ``qd``: column of angle k ``c_k = S (r_E - O_k)``,
        ``dc_k/dt = -sum_{i>=k} l_i phid_i e_i`` (O_0 the base CoM, l_0 to joint 1)."""
        phi = np.cumsum(q[2:])
        phid = np.cumsum(qd[2:])
        terms = -(self._l * phid)[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
        Jd = np.zeros((2, self.robot.n_q))
        Jd[:, 2:] = np.cumsum(terms[::-1], axis=0)[::-1].T
        return Jd

    def _evaluate(self, t: float, z: np.ndarray, with_accel: bool):
        nb = N_BASE
        q = np.ascontiguousarray(z, dtype=float)
        n = self.robot.n_joints
        r, J = np.empty(2), np.empty(2 * self.robot.n_q)
        self.robot.kernels.end_effector(q, self.robot.p, r, J)
        J = J.reshape(2, -1)
        Jb, Jm = J[:, :nb], J[:, nb:]
        G, dG, g_paper, dg_paper = self._G(q, with_accel)
        g = G[2].copy() if self.attitude_row == "exact" else g_paper
        gn = np.linalg.norm(g)
        gh = g / gn
        Js = Jm - Jb @ G  # generalized Jacobian J*
        A = np.vstack([gh, Js])
        An = A / np.linalg.norm(A, axis=1)[:, None]  # row-normalised (theory.md §5, eq. (54))
        evals, evecs = np.linalg.eigh(An @ An.T)
        sigma = math.sqrt(max(evals[0], 0.0))
        lam2, dlam2 = damping(sigma, self.damping_threshold, self.damping_max)
        p_d, pd_d, pdd_d = self.target.desired(t, self.d0)
        v = pd_d + self.gain * (p_d - r)
        w = -self.null_gain * (q[nb:] - self.q0[nb:])
        if lam2 == 0.0:  # [I A^T; A 0] [qd; mu] = [w; 0; v]
            K = np.block([[np.eye(n), A.T], [A, np.zeros((3, 3))]])
            rhs = np.concatenate([w, [0.0], v])
            sol = np.linalg.solve(K, rhs)
            qd_m, mu = sol[:n], sol[n:]
        else:  # qd = P w + B^T (B B^T + lam^2 I)^-1 (v - B w), P = I - gh^T gh, B = J* P
            P = np.eye(n) - np.outer(gh, gh)
            B = Js @ P
            M = B @ B.T + lam2 * np.eye(2)
            y = np.linalg.solve(M, v - B @ w)
            qd_m = P @ w + B.T @ y
        zdot = np.concatenate([-G @ qd_m, qd_m])
        info = (sigma, math.sqrt(lam2))
        if not with_accel:
            return zdot, None, info
        # d/dt along the plan: th0_dot = zdot[2], joints qd_m
        thd = zdot[2:]
        Gd = np.tensordot(thd, dG, axes=1)
        gd = Gd[2] if self.attitude_row == "exact" else dg_paper.T @ qd_m  # paper row: th0-invariant
        ghd = (gd - (gh @ gd) * gh) / gn
        Jd = self._jacobian_rate(q, zdot)
        Jsd = Jd[:, nb:] - Jd[:, :nb] @ G - Jb @ Gd
        Ad = np.vstack([ghd, Jsd])
        pdot = Js @ qd_m
        vd = pdd_d + self.gain * (pd_d - pdot)
        wd = -self.null_gain * qd_m
        if lam2 == 0.0:
            rhs = np.concatenate([wd - Ad.T @ mu, -Ad @ qd_m + np.concatenate([[0.0], vd])])
            return zdot, np.linalg.solve(K, rhs)[:n], info
        # ds/dt = e^T (Ad_n A_n^T + A_n Ad_n^T) e / (2 s), rows a_i / |a_i| differentiated
        norms = np.linalg.norm(A, axis=1)[:, None]
        And = (Ad - np.sum(An * Ad, axis=1)[:, None] * An) / norms
        e = evecs[:, 0]
        # sigma is not differentiable where it reaches 0 (a singular A); take ds/dt = 0 there
        sd = e @ (And @ An.T + An @ And.T) @ e / (2.0 * sigma) if sigma > SIGMA_FLOOR else 0.0
        lam2d = dlam2 * sd
        # d/dt of qd = P w + B^T y, y = M^-1 r: Pd, Bd = J*d P + J* Pd, yd = M^-1 (rd - Md y)
        Pd = -(np.outer(ghd, gh) + np.outer(gh, ghd))
        Bd = Jsd @ P + Js @ Pd
        rd = vd - Bd @ w - B @ wd
        Md = Bd @ B.T + B @ Bd.T + lam2d * np.eye(2)
        yd = np.linalg.solve(M, rd - Md @ y)
        return zdot, Pd @ w + P @ wd + Bd.T @ y + B.T @ yd, info

    # ------------------------------------------------ Planner protocol
    def initial_state(self, q_m0: np.ndarray) -> np.ndarray:
        """``q_p(0) = [q_b(0), q_m(0)]``: the plan starts at the initial configuration."""
        return np.concatenate([self.q0[:N_BASE], np.asarray(q_m0, dtype=float)])

    def derivative(self, t: float, z: np.ndarray) -> np.ndarray:
        """``dq_p/dt = [-G qd_m; qd_m]`` with ``qd_m`` from the resolved-rate law."""
        return self._evaluate(t, z, False)[0]

    def reference(self, t: float, z: np.ndarray) -> CaptureReference:
        """Desired joint motion at plan state ``z``, with ``sigma_min`` and ``damping``."""
        zdot, qdd, (sigma, lam) = self._evaluate(t, z, True)
        return CaptureReference(z[N_BASE:].copy(), zdot[N_BASE:].copy(), qdd, sigma, lam)

    def commanded_velocity(self, t: float, z: np.ndarray) -> np.ndarray:
        """``v = pd_d + K (p_d - p)`` at plan state ``z``, shape (2,), [m/s]."""
        p_d, pd_d, _ = self.target.desired(t, self.d0)
        return pd_d + self.gain * (p_d - self.robot.end_effector(z))


# =============================================================== spatial robots (theory.md §10.11)
MIN_SPATIAL_CAPTURE_JOINTS = 6
"""The 3 attitude rows ``G_w`` and the 3 position rows ``J*_v`` of ``A qd_m = b`` need 6 joint rates
(theory.md eq. (72)); fewer joints leave no rate that holds the attitude and tracks the path."""


def _unit_axis(axis, rate: float) -> np.ndarray:
    from .._validate import check_vector, show

    a = check_vector(axis, 3, "spin_axis")
    norm = float(np.linalg.norm(a))
    if not norm > 0:
        if rate == 0.0:
            return np.array([0.0, 0.0, 1.0])
        raise ValueError(f"spin_axis: must not be zero when spin_rate = {show(rate)}, got {show(a)}")
    return a / norm


def _so3_exp(w: np.ndarray) -> np.ndarray:
    """``exp([w]x)`` (Rodrigues), shape (3, 3)."""
    from ..model.spatial_robot import skew

    a = float(np.linalg.norm(w))
    W = skew(w)
    if a < 1e-8:
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + math.sin(a) / a * W + (1.0 - math.cos(a)) / a**2 * W @ W


@dataclass(frozen=True)
class SpatialTarget:
    """A target drifting in a straight line and spinning about a fixed axis through its centre (theory.md eq. (71)).

    Parameters
    ----------
    center : array_like, shape (3,), [m]
        Centre ``c0`` at t = 0, inertial frame.
    velocity : array_like, shape (3,), [m/s]
        Drift ``v_t`` of the centre.
    spin_axis : array_like, shape (3,)
        Spin axis (inertial frame), normalised; may be zero only when ``spin_rate = 0``.
    spin_rate : float, [rad/s]
        ``|w_t|``: ``w_t = spin_rate * spin_axis`` and ``R(t) = exp(t [w_t]x) R_t0``.
    orientation : 3x3 array_like, optional
        ``R_t0``, the target frame at t = 0 (default identity).
    grasp_offset : array_like, shape (3,), [m]
        Grasp point ``r_g`` relative to the centre, in the target frame.
    capture_time : float, [s]
        ``T_c``: the end effector reaches the grasp point with zero relative
        position, velocity and acceleration.
    position_tolerance : float, [m]
    speed_tolerance : float, [m/s]
        The capture succeeds when, at ``T_c``, the plant's end effector is
        within these of the grasp point and of its velocity (else ``missed``).
    """

    center: tuple = (2.0, 0.0, 0.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    spin_axis: tuple = (0.0, 0.0, 1.0)
    spin_rate: float = 0.0
    orientation: tuple | None = None
    grasp_offset: tuple = (0.0, 0.0, 0.0)
    capture_time: float = 10.0
    position_tolerance: float = 1e-3
    speed_tolerance: float = 0.02

    def __post_init__(self):
        from .._validate import check_scalar, check_vector

        rate = check_scalar(self.spin_rate, "spin_rate")
        object.__setattr__(self, "spin_rate", rate)
        object.__setattr__(self, "spin_axis", tuple(_unit_axis(self.spin_axis, rate)))
        for name in ("center", "velocity", "grasp_offset"):
            object.__setattr__(self, name, tuple(float(x) for x in check_vector(getattr(self, name), 3, name)))
        R = np.eye(3) if self.orientation is None else np.asarray(self.orientation, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise ValueError("orientation: must be a 3x3 rotation matrix")
        object.__setattr__(self, "orientation", tuple(map(tuple, R)))
        object.__setattr__(self, "capture_time", check_scalar(self.capture_time, "capture_time", 0.0))
        object.__setattr__(self, "position_tolerance", check_scalar(self.position_tolerance, "position_tolerance", 0.0))
        object.__setattr__(self, "speed_tolerance", check_scalar(self.speed_tolerance, "speed_tolerance", 0.0))

    @property
    def omega(self) -> np.ndarray:
        """``w_t`` [rad/s], shape (3,)."""
        return self.spin_rate * np.asarray(self.spin_axis)

    def rotation(self, t: float) -> np.ndarray:
        """``R(t) = exp(t [w_t]x) R_t0``, shape (3, 3)."""
        return _so3_exp(float(t) * self.omega) @ np.asarray(self.orientation)

    def grasp(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Grasp point, its velocity and acceleration at ``t`` (eq. (71)).

        Parameters
        ----------
        t : float or ndarray, shape (m,), [s]

        Returns
        -------
        p_g, pd_g, pdd_g : ndarray, shape (3,) or (m, 3)
            ``c0 + v_t t + R(t) r_g``, ``v_t + w_t x R(t) r_g`` and
            ``w_t x (w_t x R(t) r_g)`` [m, m/s, m/s^2].
        """
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        w, rg = self.omega, np.asarray(self.grasp_offset)
        r = np.array([self.rotation(tk) @ rg for tk in ts])
        wr = np.cross(w, r)
        p = np.asarray(self.center) + ts[:, None] * np.asarray(self.velocity) + r
        out = (p, np.asarray(self.velocity) + wr, np.cross(w, wr))
        return out if np.ndim(t) else tuple(a[0] for a in out)

    def desired(self, t, d0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closing path ``p_d``, ``pd_d``, ``pdd_d`` at ``t`` (eq. (52) in 3-D).

        Parameters
        ----------
        t : float or ndarray, shape (m,), [s]
        d0 : array_like, shape (3,), [m]
            ``p(0) - p_g(0)``.

        Returns
        -------
        p_d, pd_d, pdd_d : ndarray, shape (3,) or (m, 3)
            ``p_g + (1 - s) d0``, ``pd_g - sd d0``, ``pdd_g - sdd d0``.
        """
        s, sd, sdd = quintic_blend(t, self.capture_time)
        pg, vg, ag = self.grasp(t)
        d0 = np.asarray(d0, float)
        s, sd, sdd = (np.asarray(x)[..., None] for x in (s, sd, sdd))
        return pg + (1.0 - s) * d0, vg - sd * d0, ag - sdd * d0


def _virtual_links(params):
    """``W_0`` (base frame) and the virtual-link lengths ``|v_k|`` of a spatial chain (theory.md eq. (73)).

    With the CoM fixed, ``r_E = r_cm + R0 W_0 + sum_k R_k v_k``,
    ``v_k = (M_k d_k - m_k c_k) / M`` in link k's frame: ``d_k`` from joint
    k to joint k + 1 (the end effector for k = n), ``c_k`` link k's CoM,
    ``M_k = m_0 + ... + m_k``; ``W_0 = m_0 (o_1 - c_0) / M``.
    """
    links = params.lumped_links()
    masses = np.array([params.base.mass] + [l.mass for l in links])
    M = masses.sum()
    W0 = masses[0] * (np.array(links[0].origin_xyz) - np.array(params.base.com)) / M
    lengths = []
    for k, link in enumerate(links, start=1):
        d = np.array(links[k].origin_xyz) if k < len(links) else np.array(params.tip_xyz)
        lengths.append(float(np.linalg.norm((masses[:k + 1].sum() * d - link.mass * np.array(link.com)) / M)))
    return W0, np.array(lengths)


def reach_sphere(robot, q0) -> tuple[np.ndarray, float]:
    """A ball that holds every end-effector position with zero momentum and the base attitude held at ``R0(0)``.

    Parameters
    ----------
    robot : SpatialRobot
    q0 : array_like, shape (7 + n,)
        Initial configuration (it fixes the system CoM ``r_cm`` and ``R0``).

    Returns
    -------
    centre : ndarray, shape (3,), [m]
        ``r_cm + R0 W_0`` (eq. (73)).
    r_out : float, [m]
        ``sum_k |v_k|``; the reachable set lies inside (a necessary condition:
        a point inside may still be out of reach of the chain's joints).
    """
    from ..model.spatial_robot import quat_to_matrix

    q0 = np.asarray(q0, float)
    W0, lengths = _virtual_links(robot.params)
    return robot.center_of_mass(q0) + quat_to_matrix(q0[3:7]) @ W0, float(lengths.sum())


def check_reachable_spatial(robot, target: SpatialTarget, q0, T: float, h: float, margin: float = 0.0) -> str | None:
    """Why the 3-D closing path leaves the reach ball (:func:`reach_sphere`), or ``None`` if it stays inside.

    The path ``p_d(t)`` is sampled at every step ``t = k h`` of ``[0, T]``.
    """
    centre, r_out = reach_sphere(robot, q0)
    d0 = robot.end_effector(q0) - target.grasp(0.0)[0]
    t = np.arange(round(T / h) + 1) * h
    dist = np.linalg.norm(target.desired(t, d0)[0] - centre, axis=1)
    out = np.flatnonzero(dist > r_out - margin)
    if out.size == 0:
        return None
    worst = int(np.argmax(dist))
    return (f"the grasp path leaves the arm's reach at t = {t[out[0]]:.4g} s (first of {out.size} steps); worst at "
            f"t = {t[worst]:.4g} s, {dist[worst]:.4g} m from the reach centre, beyond the radius {r_out:.4g} m "
            f"(zero momentum, base attitude held; theory.md eq. (73))")


def base_radius(robot) -> float:
    """The radius [m] of the sphere about the base CoM taken as the base body: the distance to joint 1.

    The model gives the base no shape, only its mass, inertia and the place
    of joint 1, which is mounted on the base's surface: every point nearer
    the CoM than the mount is taken as inside the base.  (The radius of the
    uniform sphere of the base's mass and largest moment, sqrt(5 I / (2 m)),
    was not used: a spacecraft's panels and tanks put its moments far above a
    sphere's, 3.5 m for the paper's base, whose arm is mounted 0.5 m out.)
    Planar: ``l0``; spatial: ``|joint 1 origin - base CoM|`` in the base frame.
    """
    if family(robot).spatial:
        p = robot.params
        return float(np.linalg.norm(np.subtract(p.links[0].origin_xyz, p.base.com)))
    return float(robot.p[0])


def check_outside_base(robot, target, q0, T: float, h: float) -> str | None:
    """Why the grasp point passes inside the base body (:func:`base_radius`), or ``None`` if it never does.

    The grasp point's path (not the arm's closing path) is sampled at every
    step of ``[0, T]`` against the base CoM at ``t = 0``: under zero momentum
    the base, much heavier than the arm, moves by centimetres while the arm
    closes (theory.md §5).
    """
    q0 = np.asarray(q0, float)
    if family(robot).spatial:
        from ..model.spatial_robot import quat_to_matrix

        com0 = q0[:3] + quat_to_matrix(q0[3:7]) @ np.asarray(robot.params.base.com, float)
    else:
        com0 = robot.points(q0)["C0"]
    r = base_radius(robot)
    t = np.arange(round(T / h) + 1) * h
    dist = np.linalg.norm(target.grasp(t)[0] - com0, axis=1)
    inside = np.flatnonzero(dist < r)
    if inside.size == 0:
        return None
    k = int(inside[0])
    return (f"the grasp point passes inside the base at t = {t[k]:.4g} s, {dist[k]:.4g} m from the base CoM, "
            f"within the base's radius {r:.4g} m (the distance from its CoM to joint 1; theory.md §5)")


SPATIAL_DAMPING_THRESHOLD = 0.004
"""Default ``s0`` of the damping rule (eq. (54)) for a spatial robot (:class:`SpatialCapturePlanner`; the config's
``planner.damping_threshold`` of a spatial case).

The row-normalised ``[G_w; J*_v]`` has 6 rows against the planar ``[g; J*]``'s 3, so its smallest
singular value is about ten times smaller at comparable poses: over 2000 random poses (every joint
uniform in [-pi, pi]) of examples/seven_dof_satellite.urdf its percentiles 10 / 25 / 50 / 90 % are
0.0010 / 0.0029 / 0.0078 / 0.033, against 0.013 / 0.033 / 0.071 / 0.33 for the planar paper arm, where
the planar default 0.04 damps 30 % of the poses.  0.004 damps the same share of the satellite arm's
poses (30 %); 0.04 would damp 93 % (tests/test_spatial_damping.py)."""


@dataclass
class SpatialCapturePlanner:
    """Reactionless resolved-rate capture for a spatial robot (theory.md §10, eqs. (71)-(78)).

    The planner state is ``z = q_md`` (n), stepped by classical RK4 with the
    plant as every planner's.  The planned configuration is a function of it
    (:meth:`planned_configuration`): along the plan ``w_b = -G_w qd_md = 0``
    exactly (the attitude rows are constraints), so the planned base attitude
    is ``R0(0)``, and zero momentum fixes the system CoM, so the planned base
    origin is ``r_cm - R0 c_b(q_md)`` (eq. (74)).

    Rates (eq. (75)), with ``P = I - G_w^+ G_w`` (eq. (66)), ``B = J*_v P``::

        qd_md = P w + B^T (B B^T + lambda^2 I_3)^-1 (v - B w)
        v = pd_d + K (p_d - p),   w = -k_null (q_md - q_m(0))

    ``lambda = 0`` above the damping threshold (the exact solution of
    ``[G_w; J*_v] qd = [0; v]`` closest to ``w``), the rule of eq. (54) below.
    ``qdd_md`` is its analytic time derivative (eq. (77)).

    Parameters
    ----------
    robot : SpatialRobot
        The model the plan is made on (theory.md §1.5).
    target : SpatialTarget
    q0 : array_like, shape (7 + n,)
        The initial configuration ``[r0, quat (x, y, z, w), th]``.
    gain : float, [1/s]
        ``K``.
    damping_threshold : float
        ``s0`` of the damping rule (row-normalised singular value of ``[G_w; J*_v]``); 0 disables it;
        default :data:`SPATIAL_DAMPING_THRESHOLD`.
    damping_max : float, [m]
        ``lambda_max``.
    null_gain : float, [1/s]
        ``k_null`` of ``w``.
    orientation : bool
        The end-effector orientation as 3 more task rows; needs n >= 9 joints
        (3 + 6 rows), more than this build's spatial kernels (n <= 7), so it is
        refused with that message.

    Raises
    ------
    ValueError
        Fewer than :data:`MIN_SPATIAL_CAPTURE_JOINTS` joints, a robot that is
        not spatial, ``orientation = True``, or a ``q0`` of the wrong size.
    """

    robot: object
    target: SpatialTarget
    q0: np.ndarray
    gain: float = 1.0
    damping_threshold: float = SPATIAL_DAMPING_THRESHOLD
    damping_max: float = 0.05
    null_gain: float = 0.0
    orientation: bool = False
    attitude_row: str = field(default="exact", init=False)
    d0: np.ndarray = field(init=False)

    def __post_init__(self):
        from ..model.family import family
        from ..model.spatial_robot import quat_to_matrix

        if not family(self.robot).spatial:
            raise ValueError("robot: the spatial capture planner needs a SpatialRobot (use CapturePlanner for a planar one)")
        n = self.robot.n_joints
        rows = 9 if self.orientation else MIN_SPATIAL_CAPTURE_JOINTS
        if self.orientation:
            raise ValueError(f"orientation: the orientation task needs n >= 9 joints (3 attitude + 6 task rows of "
                             f"[G_w; J*] qd_m = [0; v, w]); this robot has {n} and this build's spatial kernels go "
                             f"up to n = 7")
        if n < rows:
            raise ValueError(f"robot: the spatial capture planner needs at least {rows} joints (3 attitude rows G_w "
                             f"and 3 position rows J*_v of A qd_m = [0; v]), got {n}")
        self.q0 = np.array(self.q0, dtype=float)
        if self.q0.shape != (self.robot.nq,):
            raise ValueError(f"q0: must have {self.robot.nq} values [r0, quat (x, y, z, w), th], got shape {self.q0.shape}")
        self._R0 = quat_to_matrix(self.q0[3:7])
        self._rcm = self.robot.center_of_mass(self.q0)
        self.d0 = self.robot.end_effector(self.q0) - self.target.grasp(0.0)[0]
        links = self.robot.params.lumped_links()
        self._axes = np.array([l.axis for l in links])  # joint axes in their link frames
        nv = self.robot.nv
        self._D, self._dD = np.empty(nv * nv), np.empty(n * nv * nv)
        self._X, self._J = np.empty(12), np.empty(6 * nv)
        self._Xb = np.empty(12 * (n + 1))

    # ------------------------------------------------------------ geometry
    def planned_configuration(self, z: np.ndarray) -> np.ndarray:
        """``q_p = [r_cm - R0 c_b(z), quat(0), z]``, shape (7 + n,) (eq. (74)): the planned base pose."""
        q = self.robot.neutral()
        q[7:] = z
        c_b = self.robot.center_of_mass(q)  # the CoM in the base frame (base at the neutral pose)
        q[:3] = self._rcm - self._R0 @ c_b
        q[3:7] = self.q0[3:7]
        return q

    def _G(self, q: np.ndarray, partials: bool):
        """``G = D_b^-1 D_bm`` (6 x n) and ``dG/dth_j`` (n, 6, n), eqs. (65), (67)."""
        from .rns import spatial_attitude_rows

        nv = self.robot.nv
        self.robot.kernels.mass_matrix(q, self.robot.p, self._D)
        dD = None
        if partials:
            self.robot.kernels.mass_matrix_partials(q, self.robot.p, self._dD)
            dD = self._dD.reshape(-1, nv, nv)
        return spatial_attitude_rows(self._D.reshape(nv, nv), dD, rows=range(6))

    def _jacobian_rate(self, q: np.ndarray, nu: np.ndarray, r_E: np.ndarray) -> np.ndarray:
        """``dJ/dt`` (6, 6 + n) of the inertial end-effector Jacobian along ``nu = [v_b, w_b, qd]`` (eq. (76)).

        Columns: base linear ``R0``, base angular ``-[r_E - r0]x R0``; joint j
        ``[a_j x (r_E - o_j); a_j]``.  With world angular velocities
        ``w_k = R0 w_b + sum_{j<=k} a_j qd_j`` and point velocities
        ``dx/dt = R0 v_b + (R0 w_b) x (x - r0) + sum_j a_j qd_j x (x - o_j)``
        (joints below x), ``da_j/dt = w_j x a_j``.
        """
        n = self.robot.n_joints
        self.robot.kernels.body_poses(q, self.robot.p, self._Xb)
        X = self._Xb.reshape(n + 1, 12)
        R0, r0 = X[0, 3:].reshape(3, 3), X[0, :3]
        o = X[1:, :3]
        a = np.array([X[j + 1, 3:].reshape(3, 3) @ self._axes[j] for j in range(n)])
        qd = nu[6:]
        w0, v0 = R0 @ nu[3:6], R0 @ nu[:3]
        wj = w0 + np.cumsum(a * qd[:, None], axis=0)  # w_j: body j's angular velocity

        def vel(x, upto):
            v = v0 + np.cross(w0, x - r0)
            for j in range(upto):
                v = v + qd[j] * np.cross(a[j], x - o[j])
            return v

        vE = vel(r_E, n)
        Jd = np.zeros((6, 6 + n))
        W0 = np.array([[0.0, -w0[2], w0[1]], [w0[2], 0.0, -w0[0]], [-w0[1], w0[0], 0.0]])
        Jd[:3, :3] = W0 @ R0
        rel, drel = r_E - r0, vE - v0
        S = lambda x: np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])  # noqa: E731
        Jd[:3, 3:6] = -(S(drel) @ R0 + S(rel) @ W0 @ R0)
        for j in range(n):
            ad = np.cross(wj[j], a[j])
            oj_dot = vel(o[j], j)
            Jd[:3, 6 + j] = np.cross(ad, r_E - o[j]) + np.cross(a[j], vE - oj_dot)
            Jd[3:, 6 + j] = ad
        return Jd

    def _evaluate(self, t: float, z: np.ndarray, with_accel: bool):
        from .rns import rows_projector, rows_projector_rate

        q = self.planned_configuration(z)
        self.robot.kernels.end_effector(q, self.robot.p, self._X, self._J)
        pe = self._X[:3].copy()
        J = self._J.reshape(6, -1)
        G, dG = self._G(q, with_accel)
        Gw = G[3:6]
        Js = (J[:, 6:] - J[:, :6] @ G)[:3]  # J*_v, eq. (72)
        P, Gp = rows_projector(Gw)
        A = np.vstack([Gw, Js])
        norms = np.linalg.norm(A, axis=1)[:, None]
        An = A / norms  # row-normalised (eq. (54))
        evals, evecs = np.linalg.eigh(An @ An.T)
        sigma = math.sqrt(max(evals[0], 0.0))
        lam2, dlam2 = damping(sigma, self.damping_threshold, self.damping_max)
        p_d, pd_d, pdd_d = self.target.desired(t, self.d0)
        v = pd_d + self.gain * (p_d - pe)
        w = -self.null_gain * (z - self.q0[7:])
        Bs = Js @ P
        M = Bs @ Bs.T + lam2 * np.eye(3)
        y = np.linalg.solve(M, v - Bs @ w)
        qd_m = P @ w + Bs.T @ y  # eq. (75)
        info = (sigma, math.sqrt(lam2))
        if not with_accel:
            return qd_m, None, info
        # d/dt along the plan (eq. (77)): nu = [-G qd_m; qd_m], Gdot = sum_j dG/dth_j qd_j
        nu = np.concatenate([-G @ qd_m, qd_m])
        Gd = np.tensordot(qd_m, dG, axes=1)
        Jd = self._jacobian_rate(q, nu, pe)
        Jsd = (Jd[:, 6:] - Jd[:, :6] @ G - J[:, :6] @ Gd)[:3]
        Pd = rows_projector_rate(Gp, Gd[3:6], P)
        Bsd = Jsd @ P + Js @ Pd
        vd = pdd_d + self.gain * (pd_d - Js @ qd_m)
        wd = -self.null_gain * qd_m
        if lam2 > 0.0 and sigma > SIGMA_FLOOR:
            Ad = np.vstack([Gd[3:6], Jsd])
            And = (Ad - np.sum(An * Ad, axis=1)[:, None] * An) / norms
            e = evecs[:, 0]
            lam2d = dlam2 * (e @ (And @ An.T + An @ And.T) @ e) / (2.0 * sigma)
        else:
            lam2d = 0.0
        rd = vd - Bsd @ w - Bs @ wd
        Md = Bsd @ Bs.T + Bs @ Bsd.T + lam2d * np.eye(3)
        yd = np.linalg.solve(M, rd - Md @ y)
        return qd_m, Pd @ w + P @ wd + Bsd.T @ y + Bs.T @ yd, info

    # ------------------------------------------------ Planner protocol
    def initial_state(self, q_m0: np.ndarray) -> np.ndarray:
        """``q_md(0) = q_m(0)``."""
        return np.array(q_m0, dtype=float)

    def derivative(self, t: float, z: np.ndarray) -> np.ndarray:
        """``dq_md/dt = qd_md``, eq. (75)."""
        return self._evaluate(t, z, False)[0]

    def reference(self, t: float, z: np.ndarray) -> CaptureReference:
        """Desired joint motion at plan state ``z``, with ``sigma_min`` and ``damping``."""
        qd, qdd, (sigma, lam) = self._evaluate(t, z, True)
        return CaptureReference(np.array(z, dtype=float), qd, qdd, sigma, lam)

    def commanded_velocity(self, t: float, z: np.ndarray) -> np.ndarray:
        """``v = pd_d + K (p_d - p)`` at plan state ``z``, shape (3,), [m/s]."""
        p_d, pd_d, _ = self.target.desired(t, self.d0)
        return pd_d + self.gain * (p_d - self.robot.end_effector(self.planned_configuration(z)))
