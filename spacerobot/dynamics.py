"""Free-floating robot dynamics on top of the generated C kernels.

Equation of motion (paper.md eq. (1), (5), §8.1)::

    D(q) qdd + H(q, qd) qd = [0_3; tau]

with ``q = [x0, y0, th0, th1, th2, th3]`` (base position, base attitude,
relative joint angles).  The base is never actuated.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from . import _kernels
from ._validate import check_vector
from .params import RobotParams

N_BASE = 3
"""Number of base coordinates ``x0, y0, th0``."""


class Robot:
    """Compiled dynamics of a planar free-floating robot.

    Parameters
    ----------
    params : RobotParams, optional
        Physical parameters; default the paper's Table 1 (paper.md §8.5).

    Notes
    -----
    Every method validates its arguments and returns fresh arrays.  The
    ``*_into`` style kernels in :mod:`spacerobot._kernels` are the unchecked
    fast path used by the simulation loop.
    """

    def __init__(self, params: RobotParams | None = None):
        params = RobotParams() if params is None else params
        if not isinstance(params, RobotParams):
            raise ValueError(f"params must be a RobotParams, got {type(params).__name__}")
        if params.n_links != _kernels.N_LINKS:
            raise ValueError(
                f"params describe {params.n_links} links but the compiled kernels are for {_kernels.N_LINKS}; "
                f"run `python -m derive --n-links {params.n_links}` and rebuild"
            )
        if params.names(params.n_links) != _kernels.PARAM_NAMES:
            raise RuntimeError("RobotParams field order disagrees with the generated PARAM_NAMES; run `make derive`")
        self.params = params
        self.p = params.as_array()
        self.n_q = N_BASE + params.n_links
        self.n_joints = params.n_links

    # ---------------------------------------------------------- validation
    def _q(self, q, name="q"):
        return check_vector(q, self.n_q, name)

    # ------------------------------------------------------------- kernels
    def mass_matrix(self, q) -> np.ndarray:
        """Inertia matrix ``D(q)``, eq. (1).

        Parameters
        ----------
        q : array_like, shape (6,), [m, m, rad, rad, rad, rad]

        Returns
        -------
        ndarray, shape (6, 6), [kg, kg m, kg m^2]
            Symmetric positive definite.
        """
        D = np.empty(self.n_q * self.n_q)
        _kernels.mass_matrix(self._q(q), self.p, D)
        return D.reshape(self.n_q, self.n_q)

    def bias(self, q, qd) -> np.ndarray:
        """Coriolis and centrifugal vector ``h = H(q, qd) qd``, eq. (1).

        Parameters
        ----------
        q : array_like, shape (6,), [m, m, rad, rad, rad, rad]
        qd : array_like, shape (6,), [m/s, m/s, rad/s, ...]

        Returns
        -------
        ndarray, shape (6,), [N, N, N m, N m, N m, N m]
        """
        h = np.empty(self.n_q)
        _kernels.bias(self._q(q), self._q(qd, "qd"), self.p, h)
        return h

    def mass_matrix_partials(self, q) -> np.ndarray:
        """``dD/dth_k`` for the angle coordinates ``th0..thn``.

        Returns
        -------
        ndarray, shape (n+1, 6, 6)
            ``out[k] = dD/dth_k``; D does not depend on x0, y0.
        """
        dD = np.empty((self.n_joints + 1) * self.n_q * self.n_q)
        _kernels.mass_matrix_partials(self._q(q), self.p, dD)
        return dD.reshape(self.n_joints + 1, self.n_q, self.n_q)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """Accelerations ``qdd`` for joint torques ``tau`` (base unactuated).

        Solves ``D qdd = [0; tau] - h`` by Cholesky factorization of D.

        Parameters
        ----------
        q, qd : array_like, shape (6,)
        tau : array_like, shape (3,), [N m]
            Torques delivered at joints 1..3 (after any dead zone).

        Returns
        -------
        ndarray, shape (6,), [m/s^2, m/s^2, rad/s^2, ...]
        """
        q, qd = self._q(q), self._q(qd, "qd")
        tau = check_vector(tau, self.n_joints, "tau")
        D, h = np.empty(self.n_q * self.n_q), np.empty(self.n_q)
        _kernels.mass_bias(q, qd, self.p, D, h)
        return accelerations(D.reshape(self.n_q, self.n_q), h, tau)

    def reduced_dynamics(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """Joint-space dynamics with the base eliminated (paper.md §6 item 1, §8.4).

        ``D* = D_m - D_bm^T D_b^-1 D_bm`` and ``h* = h_m - D_bm^T D_b^-1 h_b``,
        so that ``D* qdd_m + h* = tau`` under momentum conservation.

        Returns
        -------
        D_star : ndarray, shape (3, 3), [kg m^2]
        h_star : ndarray, shape (3,), [N m]
        """
        D, h = np.empty(self.n_q * self.n_q), np.empty(self.n_q)
        _kernels.mass_bias(self._q(q), self._q(qd, "qd"), self.p, D, h)
        return reduce_to_joints(D.reshape(self.n_q, self.n_q), h)

    def momentum(self, q, qd) -> np.ndarray:
        """``[p_x, p_y, L]``, L about the inertial origin (paper.md §8.1).

        Returns
        -------
        ndarray, shape (3,), [N s, N s, N m s]
        """
        out = np.empty(4)
        _kernels.momentum_energy(self._q(q), self._q(qd, "qd"), self.p, out)
        return out[:3].copy()

    def kinetic_energy(self, q, qd) -> float:
        """Kinetic energy ``T = 1/2 qd^T D qd`` [J]."""
        out = np.empty(4)
        _kernels.momentum_energy(self._q(q), self._q(qd, "qd"), self.p, out)
        return float(out[3])

    def end_effector(self, q) -> np.ndarray:
        """Position of the arm tip E, shape (2,), [m]."""
        r, J = np.empty(2), np.empty(2 * self.n_q)
        _kernels.end_effector(self._q(q), self.p, r, J)
        return r

    def end_effector_jacobian(self, q) -> np.ndarray:
        """``d r_E / d q``, shape (2, 6); ``v_E = J qd``."""
        r, J = np.empty(2), np.empty(2 * self.n_q)
        _kernels.end_effector(self._q(q), self.p, r, J)
        return J.reshape(2, self.n_q)

    def points(self, q) -> dict[str, np.ndarray]:
        """Positions of every CoM, joint and the tip.

        Returns
        -------
        dict
            ``{"C0": (2,), ..., "O1": (2,), ..., "E": (2,)}`` in metres.
        """
        r = np.empty(2 * len(_kernels.POINT_NAMES))
        _kernels.points(self._q(q), self.p, r)
        return {name: r[2 * i : 2 * i + 2].copy() for i, name in enumerate(_kernels.POINT_NAMES)}


def accelerations(D: np.ndarray, h: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Solve ``D qdd = [0; tau] - h`` (eq. (5)) by Cholesky factorization of D.

    Parameters
    ----------
    D : ndarray, shape (6, 6)
    h : ndarray, shape (6,)
    tau : ndarray, shape (3,), [N m]

    Returns
    -------
    ndarray, shape (6,)
    """
    rhs = -h
    rhs[N_BASE:] += tau
    return cho_solve(cho_factor(D, check_finite=False), rhs, check_finite=False)


def reduce_to_joints(D: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eliminate the unactuated base from ``D qdd + h = [0; tau]``.

    Parameters
    ----------
    D : ndarray, shape (6, 6)
    h : ndarray, shape (6,)

    Returns
    -------
    D_star : ndarray, shape (3, 3)
        ``D_m - D_bm^T D_b^-1 D_bm`` (paper.md §6 item 1).
    h_star : ndarray, shape (3,)
        ``h_m - D_bm^T D_b^-1 h_b``.
    """
    b = slice(0, N_BASE)
    m = slice(N_BASE, None)
    c = cho_factor(D[b, b], check_finite=False)
    X = cho_solve(c, np.column_stack([D[b, m], h[b]]), check_finite=False)
    D_star = D[m, m] - D[b, m].T @ X[:, :-1]
    return 0.5 * (D_star + D_star.T), h[m] - D[b, m].T @ X[:, -1]
