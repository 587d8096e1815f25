"""Free-floating robot dynamics on top of the generated C kernels.

Equation of motion (theory.md eqs. (1), (5), §1)::

    D(q) qdd + H(q, qd) qd = [0_3; tau]

with ``q = [x0, y0, th0, th1, ..., thn]`` (base position, base attitude,
relative joint angles), ``n_q = 3 + n``.  The base is never actuated.  The
compiled kernel set for the chain's n is picked at run time
(:func:`kernels_for`); every n in ``_kernels.SHIPPED_N_LINKS`` works without a
rebuild.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from . import _kernels
from .._validate import check_vector
from .params import RobotParams

N_BASE = 3
"""Number of base coordinates ``x0, y0, th0``."""

DERIVE_COST = (
    "Measured on 2 shared cores: `make derive N_MAX=8` takes about 1 min (the n = 8 set alone ~50 s, "
    "about x2 per extra link), `make install` about 30 s for n <= 6 (README \"Longer chains\")."
)
"""The measured cost of deriving longer chains, quoted when a chain is too long."""


def kernels_for(n_links: int):
    """The compiled kernel set of an ``n_links`` chain.

    Parameters
    ----------
    n_links : int

    Returns
    -------
    spacerobot.model._kernels.KernelSet
        Unchecked fast kernels, e.g. ``mass_bias(q, qd, p, D, h)`` writing
        into caller-owned float64 arrays of sizes ``n_q, n_q, 4n + 3,
        n_q**2, n_q``.

    Raises
    ------
    ValueError
        If this build has no kernels for ``n_links``; it says how to derive
        and build them.
    """
    if n_links not in _kernels.SHIPPED_N_LINKS:
        raise ValueError(
            f"the robot has {n_links} links, but this build ships kernels for n = 1..{_kernels.MAX_LINKS} only; "
            f"run `make derive N_MAX={n_links}` and rebuild (`make install`). {DERIVE_COST}"
        )
    return _kernels.kernel_set(n_links)


class Robot:
    """Compiled dynamics of a planar free-floating robot.

    Parameters
    ----------
    params : RobotParams, optional
        Physical parameters; default the paper's Table 1 (theory.md §9).

    Attributes
    ----------
    params : RobotParams
    p : ndarray, shape (4n + 3,)
        The kernels' parameter array (tip body lumped), ``params.as_array()``.
    n_q, n_joints : int
        ``3 + n`` coordinates and ``n`` joints.
    kernels : spacerobot.model._kernels.KernelSet
        The compiled kernels of this chain size (:func:`kernels_for`).

    Notes
    -----
    ``Robot(params)`` with a :class:`~spacerobot.model.spatial_params.SpatialParams` returns a
    :class:`~spacerobot.model.spatial_robot.SpatialRobot` (docs/theory.md §10.1: ``nq = 7 + n``,
    ``nv = 6 + n``, the same method names where the meaning is the same).

    Every method validates its arguments and returns fresh arrays.  The
    methods of ``robot.kernels`` (``mass_bias(q, qd, p, D, h)``, ...) write
    into caller-owned arrays and check only dtype and size: the fast path of
    the simulation loops.
    """

    def __new__(cls, params=None):
        from .spatial_params import SpatialParams

        if cls is Robot and isinstance(params, SpatialParams):
            from .spatial_robot import SpatialRobot

            return SpatialRobot(params)
        return super().__new__(cls)

    def __init__(self, params: RobotParams | None = None):
        params = RobotParams() if params is None else params
        if not isinstance(params, RobotParams):
            raise ValueError(f"params must be a RobotParams, got {type(params).__name__}")
        self.kernels = kernels_for(params.n_links)
        if params.names(params.n_links) != self.kernels.param_names:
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
        q : array_like, shape (n_q,), [m, m, rad, rad, ...]

        Returns
        -------
        ndarray, shape (n_q, n_q), [kg, kg m, kg m^2]
            Symmetric positive definite.
        """
        D = np.empty(self.n_q * self.n_q)
        self.kernels.mass_matrix(self._q(q), self.p, D)
        return D.reshape(self.n_q, self.n_q)

    def bias(self, q, qd) -> np.ndarray:
        """Coriolis and centrifugal vector ``h = H(q, qd) qd``, eq. (1).

        Parameters
        ----------
        q : array_like, shape (n_q,), [m, m, rad, rad, ...]
        qd : array_like, shape (n_q,), [m/s, m/s, rad/s, ...]

        Returns
        -------
        ndarray, shape (n_q,), [N, N, N m, N m, ...]
        """
        h = np.empty(self.n_q)
        self.kernels.bias(self._q(q), self._q(qd, "qd"), self.p, h)
        return h

    def mass_matrix_partials(self, q) -> np.ndarray:
        """``dD/dth_k`` for the angle coordinates ``th0..thn``.

        Returns
        -------
        ndarray, shape (n+1, n_q, n_q)
            ``out[k] = dD/dth_k``; D does not depend on x0, y0.
        """
        dD = np.empty((self.n_joints + 1) * self.n_q * self.n_q)
        self.kernels.mass_matrix_partials(self._q(q), self.p, dD)
        return dD.reshape(self.n_joints + 1, self.n_q, self.n_q)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """Accelerations ``qdd`` for joint torques ``tau`` (base unactuated).

        Solves ``D qdd = [0; tau] - h`` by Cholesky factorization of D.

        Parameters
        ----------
        q, qd : array_like, shape (n_q,)
        tau : array_like, shape (n,), [N m]
            Torques delivered at joints 1..n (after any dead zone).

        Returns
        -------
        ndarray, shape (n_q,), [m/s^2, m/s^2, rad/s^2, ...]
        """
        q, qd = self._q(q), self._q(qd, "qd")
        tau = check_vector(tau, self.n_joints, "tau")
        D, h = np.empty(self.n_q * self.n_q), np.empty(self.n_q)
        self.kernels.mass_bias(q, qd, self.p, D, h)
        return accelerations(D.reshape(self.n_q, self.n_q), h, tau)

    def reduced_dynamics(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """Joint-space dynamics with the base eliminated (theory.md eq. (40)).

        ``D* = D_m - D_bm^T D_b^-1 D_bm`` and ``h* = h_m - D_bm^T D_b^-1 h_b``,
        so that ``D* qdd_m + h* = tau`` under momentum conservation.

        Returns
        -------
        D_star : ndarray, shape (n, n), [kg m^2]
        h_star : ndarray, shape (n,), [N m]
        """
        D, h = np.empty(self.n_q * self.n_q), np.empty(self.n_q)
        self.kernels.mass_bias(self._q(q), self._q(qd, "qd"), self.p, D, h)
        return reduce_to_joints(D.reshape(self.n_q, self.n_q), h)

    def momentum(self, q, qd) -> np.ndarray:
        """``[p_x, p_y, L]``, L about the inertial origin (theory.md §1).

        Returns
        -------
        ndarray, shape (3,), [N s, N s, N m s]
        """
        out = np.empty(4)
        self.kernels.momentum_energy(self._q(q), self._q(qd, "qd"), self.p, out)
        return out[:3].copy()

    def kinetic_energy(self, q, qd) -> float:
        """Kinetic energy ``T = 1/2 qd^T D qd`` [J]."""
        out = np.empty(4)
        self.kernels.momentum_energy(self._q(q), self._q(qd, "qd"), self.p, out)
        return float(out[3])

    def end_effector(self, q) -> np.ndarray:
        """Position of the arm tip E, shape (2,), [m]."""
        r, J = np.empty(2), np.empty(2 * self.n_q)
        self.kernels.end_effector(self._q(q), self.p, r, J)
        return r

    def end_effector_jacobian(self, q) -> np.ndarray:
        """``d r_E / d q``, shape (2, n_q); ``v_E = J qd``."""
        r, J = np.empty(2), np.empty(2 * self.n_q)
        self.kernels.end_effector(self._q(q), self.p, r, J)
        return J.reshape(2, self.n_q)

    def points(self, q) -> dict[str, np.ndarray]:
        """Positions of every CoM, joint and the tip.

        Returns
        -------
        dict
            ``{"C0": (2,), ..., "O1": (2,), ..., "E": (2,)}`` in metres.
        """
        r = np.empty(2 * len(self.kernels.point_names))
        self.kernels.points(self._q(q), self.p, r)
        return {name: r[2 * i : 2 * i + 2].copy() for i, name in enumerate(self.kernels.point_names)}


def accelerations(D: np.ndarray, h: np.ndarray, tau: np.ndarray, n_base: int = N_BASE) -> np.ndarray:
    """Solve ``D qdd = [0; tau] - h`` (eq. (5); (62) for a spatial base) by Cholesky factorization of D.

    Parameters
    ----------
    D : ndarray, shape (n_base + n, n_base + n)
    h : ndarray, shape (n_base + n,)
    tau : ndarray, shape (n,), [N m]
    n_base : int
        Unactuated base velocity coordinates: 3 (planar) or 6 (spatial).

    Returns
    -------
    ndarray, shape (n_base + n,)
    """
    rhs = -h
    rhs[n_base:] += tau
    return cho_solve(cho_factor(D, check_finite=False), rhs, check_finite=False)


def reduce_to_joints(D: np.ndarray, h: np.ndarray, n_base: int = N_BASE) -> tuple[np.ndarray, np.ndarray]:
    """Eliminate the unactuated base from ``D qdd + h = [0; tau]``.

    Parameters
    ----------
    D : ndarray, shape (n_base + n, n_base + n)
    h : ndarray, shape (n_base + n,)
    n_base : int
        Base degrees of freedom: 3 for a planar base, 6 for a spatial one.

    Returns
    -------
    D_star : ndarray, shape (n, n)
        ``D_m - D_bm^T D_b^-1 D_bm`` (theory.md eq. (40)).
    h_star : ndarray, shape (n,)
        ``h_m - D_bm^T D_b^-1 h_b``.
    """
    b = slice(0, n_base)
    m = slice(n_base, None)
    c = cho_factor(D[b, b], check_finite=False)
    X = cho_solve(c, np.column_stack([D[b, m], h[b]]), check_finite=False)
    D_star = D[m, m] - D[b, m].T @ X[:, :-1]
    return 0.5 * (D_star + D_star.T), h[m] - D[b, m].T @ X[:, -1]
