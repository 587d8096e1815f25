"""Spatial free-floating robot dynamics on top of the generated C kernels (docs/theory.md §10).

Conventions (stated again in every method that takes q or v)
--------------------------------------------------------------
- ``q = [r0 (3), quat (x, y, z, w), th1..thn]``, ``n_q = 7 + n``: r0 is the
  base frame origin in the inertial frame, quat the base orientation with the
  scalar **last** (Pinocchio's order; MuJoCo stores w first, converted only in its oracle
  adapter, theory.md §10.1), unit norm;
- ``v = [v_b (3), w_b (3), dth1..dthn]``, ``n_v = 6 + n``: the velocity of the
  base frame origin and the base angular velocity, **both in the base frame**
  (Pinocchio's free-flyer convention); ``dr0/dt = R v_b``,
  ``dquat/dt = 1/2 quat (x) (w_b, 0)`` (theory.md eq. (80)).

Then ``D(th) dv/dt + h(th, v) = [0_6; tau]``, with D and h equal to
``pinocchio.crba`` and ``pinocchio.nonLinearEffects`` (gravity off) without any
conversion.  Configurations are stepped and compared only through
:meth:`~spacerobot.model.spatial_robot.SpatialRobot.integrate`, :meth:`~spacerobot.model.spatial_robot.SpatialRobot.difference` and
:meth:`~spacerobot.model.spatial_robot.SpatialRobot.neutral`: ``v`` is not the derivative of ``q``, so ``q + h v``
means nothing.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from . import _spatial_kernels
from .._validate import check_vector
from .robot import reduce_to_joints
from .spatial_params import SpatialParams

N_BASE = 6
"""Base velocity coordinates ``v_b, w_b``."""
QUAT_TOL = 1e-6
"""Largest accepted ``| |quat| - 1 |`` in a configuration."""


def kernels_for(n: int):
    """The compiled spatial kernel set of an n-joint chain (ValueError if this build has none)."""
    if n not in _spatial_kernels.SHIPPED_N_JOINTS:
        raise ValueError(
            f"the robot has {n} joints, but this build ships spatial kernels for n = 1..{_spatial_kernels.MAX_JOINTS} "
            f"only; run `make derive SPATIAL_N_MAX={n}` and rebuild (`make install`)"
        )
    return _spatial_kernels.kernel_set(n)


# --------------------------------------------------------------- Lie group
def skew(w) -> np.ndarray:
    """``[w]x``, shape (3, 3)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def quat_to_matrix(quat) -> np.ndarray:
    """Rotation of a unit quaternion ``(x, y, z, w)`` (scalar last), shape (3, 3)."""
    x, y, z, w = quat
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product ``a (x) b`` of quaternions stored ``(x, y, z, w)``."""
    av, aw, bv, bw = np.asarray(a[:3]), a[3], np.asarray(b[:3]), b[3]
    return np.r_[aw * bv + bw * av + np.cross(av, bv), aw * bw - av @ bv]


def se3_exp(u, w) -> tuple[np.ndarray, np.ndarray]:
    """``exp`` of the body twist ``(u, w)`` [m, rad]: ``(dq, p)``, the rotation as a quaternion (x, y, z, w) and the translation.

    ``p = V(w) u`` with ``V = 1 + (1 - cos a)/a^2 [w]x + (a - sin a)/a^3 [w]x^2``, ``a = |w|``.
    """
    a = float(np.linalg.norm(w))
    W = skew(w)
    if a < 1e-6:  # series, error < a^4
        c1, c2, half = 0.5 - a * a / 24.0, 1.0 / 6.0 - a * a / 120.0, 0.5 - a * a / 48.0
    else:
        c1, c2, half = (1.0 - np.cos(a)) / a**2, (a - np.sin(a)) / a**3, np.sin(a / 2) / a
    dq = np.r_[half * np.asarray(w, float), np.cos(a / 2)]
    return dq, (np.eye(3) + c1 * W + c2 * W @ W) @ np.asarray(u, float)


def se3_log(dq, p) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`se3_exp`: the twist ``(u, w)`` of a quaternion (x, y, z, w) and a translation."""
    dq = np.asarray(dq, float) * (1.0 if dq[3] >= 0 else -1.0)
    s = float(np.linalg.norm(dq[:3]))
    a = 2.0 * np.arctan2(s, dq[3])
    w = dq[:3] * (a / s if s > 1e-12 else 2.0)
    W = skew(w)
    if a < 1e-6:
        c = 1.0 / 12.0 + a * a / 720.0
    else:
        c = (1.0 - a * np.sin(a) / (2.0 * (1.0 - np.cos(a)))) / a**2
    return (np.eye(3) - 0.5 * W + c * W @ W) @ np.asarray(p, float), w


def motion_cross(x, y) -> np.ndarray:
    """``ad_x y`` for twists ``[lin; ang]``: ``[w_x x v_y + v_x x w_y ; w_x x w_y]``."""
    return np.r_[np.cross(x[3:], y[:3]) + np.cross(x[:3], y[3:]), np.cross(x[3:], y[3:])]


class SpatialRobot:
    """Compiled dynamics of a spatial free-floating robot (module docstring for q and v).

    Parameters
    ----------
    params : SpatialParams

    Attributes
    ----------
    params : SpatialParams
    p : ndarray
        The kernels' parameter array (:meth:`~spacerobot.model.spatial_params.SpatialParams.as_array`).
    nq, nv, n_joints : int
        ``7 + n``, ``6 + n`` and ``n``.
    kernels : spacerobot.model._spatial_kernels.SpatialKernelSet
        The unchecked fast kernels (``mass_bias(q, v, p, D, h)``, ...).
    """

    def __init__(self, params: SpatialParams):
        if not isinstance(params, SpatialParams):
            raise ValueError(f"params must be a SpatialParams, got {type(params).__name__}")
        self.kernels = kernels_for(params.n_links)
        self.params = params
        self.p = params.as_array()
        if self.p.size != self.kernels.np:
            raise RuntimeError("SpatialParams.as_array disagrees with the generated kernels; run `make derive`")
        self.n_joints = params.n_links
        self.nq, self.nv = 7 + self.n_joints, 6 + self.n_joints
        links = params.lumped_links()
        self._masses = np.array([params.base.mass] + [l.mass for l in links])
        self._coms = np.array([params.base.com] + [l.com for l in links])

    # ---------------------------------------------------------- validation
    def _q(self, q, name="q") -> np.ndarray:
        q = check_vector(q, self.nq, name)
        norm = float(np.linalg.norm(q[3:7]))
        if abs(norm - 1.0) > QUAT_TOL:
            raise ValueError(f"{name}[3:7]: the base quaternion (x, y, z, w) must have unit norm, got norm {norm!r}")
        return q

    def _v(self, v, name="v") -> np.ndarray:
        return check_vector(v, self.nv, name)

    # --------------------------------------------------------- Lie group
    def neutral(self) -> np.ndarray:
        """The configuration at the origin: ``[0, 0, 0, 0, 0, 0, 1, 0...]``, shape (n_q,)."""
        q = np.zeros(self.nq)
        q[6] = 1.0
        return q

    def integrate(self, q, v, dt: float = 1.0) -> np.ndarray:
        """The configuration reached from ``q`` moving with constant velocity ``v`` for ``dt`` (theory.md §10.1, §10.7).

        The base pose is composed with ``exp`` of the SE(3) twist ``dt [v_b; w_b]``
        (base frame; Pinocchio's ``integrate``); the joints move by ``dt dth``.
        The quaternion (x, y, z, w) is renormalised.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]`` [m, -, rad].
        v : array_like, shape (n_v,)
            ``[v_b, w_b (base frame), dth]`` [m/s, rad/s, rad/s].
        dt : float, [s]

        Returns
        -------
        ndarray, shape (n_q,)
        """
        q, v = self._q(q), self._v(v)
        return self._integrate(q, v * dt)

    def _integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        dq, p = se3_exp(dv[:3], dv[3:6])
        out = np.empty(self.nq)
        out[:3] = q[:3] + quat_to_matrix(q[3:7]) @ p
        quat = quat_multiply(q[3:7], dq)
        out[3:7] = quat / np.linalg.norm(quat)
        out[7:] = q[7:] + dv[6:]
        return out

    def difference(self, q0, q1) -> np.ndarray:
        """The velocity ``v`` with ``integrate(q0, v, 1) == q1`` (the SE(3) log of the base pose).

        Parameters
        ----------
        q0, q1 : array_like, shape (n_q,)
            Configurations ``[r0, quat (x, y, z, w), th]``.

        Returns
        -------
        ndarray, shape (n_v,)
            ``[v_b, w_b (base frame of q0), dth]`` for unit time.
        """
        q0, q1 = self._q(q0, "q0"), self._q(q1, "q1")
        conj = np.r_[-q0[3:6], q0[6]]
        dq = quat_multiply(conj, q1[3:7])
        p = quat_to_matrix(q0[3:7]).T @ (q1[:3] - q0[:3])
        u, w = se3_log(dq, p)
        return np.r_[u, w, q1[7:] - q0[7:]]

    # ----------------------------------------------------------- kernels
    def mass_matrix(self, q) -> np.ndarray:
        """Inertia matrix ``D(th)`` (composite-rigid-body algorithm), equal to ``pinocchio.crba``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``; D depends on th only.

        Returns
        -------
        ndarray, shape (n_v, n_v)
            Symmetric positive definite, rows/columns in ``v`` order
            ``[v_b, w_b (base frame), dth]`` [kg, kg m, kg m^2].
        """
        D = np.empty(self.nv * self.nv)
        self.kernels.mass_matrix(self._q(q), self.p, D)
        return D.reshape(self.nv, self.nv)

    def bias(self, q, v) -> np.ndarray:
        """``h(th, v)``: Coriolis and centrifugal forces (RNEA with zero acceleration), equal to ``pinocchio.nonLinearEffects``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``.
        v : array_like, shape (n_v,)
            ``[v_b, w_b (both base frame), dth]``.

        Returns
        -------
        ndarray, shape (n_v,)
            ``[force (3) N, moment about the base origin (3) N m, both base frame; joint torques N m]``.
        """
        h = np.empty(self.nv)
        self.kernels.bias(self._q(q), self._v(v), self.p, h)
        return h

    def _mass_bias(self, q, v):
        D, h = np.empty(self.nv * self.nv), np.empty(self.nv)
        self.kernels.mass_bias(self._q(q), self._v(v), self.p, D, h)
        return D.reshape(self.nv, self.nv), h

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """Accelerations ``dv/dt`` for joint torques ``tau`` (base unactuated, no gravity).

        Solves ``D dv/dt = [0_6; tau] - h`` by Cholesky factorization.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``.
        v : array_like, shape (n_v,)
            ``[v_b, w_b (base frame), dth]``.
        tau : array_like, shape (n,), [N m]

        Returns
        -------
        ndarray, shape (n_v,)
            ``[dv_b/dt, dw_b/dt (base frame), ddth]`` (the derivative of v's
            components, as ``pinocchio.aba`` returns).
        """
        tau = check_vector(tau, self.n_joints, "tau")
        D, h = self._mass_bias(q, v)
        rhs = -h
        rhs[N_BASE:] += tau
        return cho_solve(cho_factor(D, check_finite=False), rhs, check_finite=False)

    def reduced_dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """Joint-space dynamics with the 6-DoF base eliminated (theory.md §10.8, eq. (40)).

        ``D* = D_m - D_bm^T D_b^-1 D_bm`` and ``h* = h_m - D_bm^T D_b^-1 h_b``.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``.
        v : array_like, shape (n_v,)
            ``[v_b, w_b (base frame), dth]``.

        Returns
        -------
        D_star : ndarray, shape (n, n), [kg m^2]
        h_star : ndarray, shape (n,), [N m]
        """
        return reduce_to_joints(*self._mass_bias(q, v), n_base=N_BASE)

    def mass_matrix_partials(self, q) -> np.ndarray:
        """``dD/dth_k`` for k = 1..n.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``.

        Returns
        -------
        ndarray, shape (n, n_v, n_v)
            ``out[k - 1] = dD/dth_k``.
        """
        dD = np.empty(self.n_joints * self.nv * self.nv)
        self.kernels.mass_matrix_partials(self._q(q), self.p, dD)
        return dD.reshape(self.n_joints, self.nv, self.nv)

    def momentum(self, q, v) -> np.ndarray:
        """Linear and angular momentum (about the inertial origin), both in the inertial frame.

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``.
        v : array_like, shape (n_v,)
            ``[v_b, w_b (base frame), dth]``.

        Returns
        -------
        ndarray, shape (6,)
            ``[p (3) N s, L (3) N m s]``; conserved when only joint torques act.
        """
        out = np.empty(7)
        self.kernels.momentum_energy(self._q(q), self._v(v), self.p, out)
        return out[:6].copy()

    def kinetic_energy(self, q, v) -> float:
        """Kinetic energy ``T = 1/2 v^T D v`` [J] (summed body by body in the kernel).

        Parameters
        ----------
        q : array_like, shape (n_q,)
        v : array_like, shape (n_v,)
            Conventions as :meth:`momentum`.
        """
        out = np.empty(7)
        self.kernels.momentum_energy(self._q(q), self._v(v), self.p, out)
        return float(out[6])

    def body_poses(self, q) -> list[tuple[np.ndarray, np.ndarray]]:
        """World pose of the base frame and of every link frame (URDF link frames).

        Parameters
        ----------
        q : array_like, shape (n_q,)
            ``[r0, quat (x, y, z, w), th]``.

        Returns
        -------
        list of (ndarray (3,), ndarray (3, 3))
            ``(origin [m], rotation body -> inertial)`` for bodies 0..n.
        """
        X = np.empty(12 * (self.n_joints + 1))
        self.kernels.body_poses(self._q(q), self.p, X)
        X = X.reshape(-1, 12)
        return [(x[:3].copy(), x[3:].reshape(3, 3).copy()) for x in X]

    def center_of_mass(self, q) -> np.ndarray:
        """System CoM in the inertial frame [m], shape (3,) (a fixed point when the momentum is zero)."""
        poses = self.body_poses(q)
        c = sum(m * (o + R @ com) for m, com, (o, R) in zip(self._masses, self._coms, poses))
        return c / self._masses.sum()

    def _end_effector(self, q):
        X, J = np.empty(12), np.empty(6 * self.nv)
        self.kernels.end_effector(self._q(q), self.p, X, J)
        return X, J.reshape(6, self.nv)

    def end_effector(self, q) -> np.ndarray:
        """End-effector position in the inertial frame [m], shape (3,); ``q = [r0, quat (x, y, z, w), th]``."""
        return self._end_effector(q)[0][:3].copy()

    def end_effector_pose(self, q) -> tuple[np.ndarray, np.ndarray]:
        """End-effector frame: ``(position (3,) [m], rotation (3, 3) frame -> inertial)``; ``q = [r0, quat (x, y, z, w), th]``."""
        X, _ = self._end_effector(q)
        return X[:3].copy(), X[3:].reshape(3, 3).copy()

    def end_effector_jacobian(self, q) -> np.ndarray:
        """``J``, shape (6, n_v): ``[v_E; w_E] = J v``, both in the inertial frame, linear rows first.

        ``v_E`` is the velocity of the end-effector frame origin, ``v`` is
        ``[v_b, w_b (base frame), dth]`` (Pinocchio's ``LOCAL_WORLD_ALIGNED``
        frame Jacobian).
        """
        return self._end_effector(q)[1].copy()
