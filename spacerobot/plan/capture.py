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
    """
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
