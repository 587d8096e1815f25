"""Reaction-null-space (RNS) planner (theory.md §3, eqs. (9), (14), (15), (43), (44)).

The planned joint motion keeps the base attitude still:

    qd_md  = B(q_md) xi,        B = I - g^T g / (g g^T)           eq. (14)
    qdd_md = Bdot(q_md, qd_md) xi                                   eq. (44)

with constant ``xi = xi0`` and the coupling row ``g(q_m)`` (1x3):

* ``"paper"``: ``g`` = row 3 of ``D_bm`` (eq. (9));
* ``"exact"``: ``g`` = row 3 of ``D_b^-1 D_bm``, so ``th0_dot = -g qd_m``
  once linear and angular momentum vanish (theory.md eq. (43)).

``dg/dq_m`` comes from the generated ``dD/dth_k`` kernel, never from finite
differences.

On a spatial robot (theory.md §10.9, eqs. (65)-(70)) the attitude
rows are the three rows ``G_w`` of ``G = D_b^-1 D_bm`` (6 x n) that give the
base angular velocity, and the plan is

    qd_md  = P xi,      P = I - G_w^+ G_w,  G_w^+ = G_w^T (G_w G_w^T)^-1     eq. (66)
    qdd_md = Pdot xi,   Pdot = -G_w^+ Gdot_w P - (G_w^+ Gdot_w P)^T          eq. (69)

with ``Gdot_w = sum_j dG_w/dth_j qd_md,j`` from ``SpatialRobot.mass_matrix_partials``
(eq. (67)); only these exact rows exist in 3-D (``mode = "paper"`` is refused),
and ``n`` must exceed the number of rows (3; 1 for a chain that stays planar,
:func:`spacerobot.model.family.stays_planar`), else there is no null space.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ..model.family import family, stays_planar
from ..model.robot import N_BASE, Robot
from ..model.params import RobotParams
from ..control.protocols import Reference

PLANNER_MODES = ("paper", "exact")


def default_mode(params: RobotParams) -> str:
    """The attitude row used when none is named: ``"paper"`` on the paper's robot, ``"exact"`` on any other.

    The paper's row (eq. 9) ignores the coupling through base translation
    (theory.md §3); on the paper's heavy base that costs about 2e-5 rad
    over 66 s, but on a light base it drifts the attitude many times more
    than the exact row (examples/light_base.toml, a 4-link arm on a base of a
    fifth of the paper's mass: 6.7e-4 against 4.8e-5 rad).  So the paper's row is the
    default only where the paper chose it: on Table 1's robot (theory.md §9).

    Parameters
    ----------
    params : RobotParams
        The robot the planner plans on.
    """
    return "paper" if params.as_array().tolist() == RobotParams().as_array().tolist() else "exact"

DEFAULT_ACCEL_LIMIT_DEG_S2 = 0.05
"""(qdd_m)_in per joint, theory.md eq. (15) [deg/s^2]."""


def attitude_row(D: np.ndarray, dD: np.ndarray | None, mode: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Coupling row ``g`` and its joint-angle derivatives (theory.md §3).

    Parameters
    ----------
    D : ndarray, shape (3 + n, 3 + n)
        Inertia matrix at the configuration.
    dD : ndarray, shape (1 + n, 3 + n, 3 + n) or None
        ``dD/dth_k`` for ``k = 0..n`` from the generated kernel.  ``None``
        skips the derivative.
    mode : {"paper", "exact"}

    Returns
    -------
    g : ndarray, shape (n,), [kg m^2] ("paper") or [-] ("exact")
    dg : ndarray, shape (n, n) or None
        ``dg[j] = dg/dth_{j+1}``.
    """
    b, m = slice(0, N_BASE), slice(N_BASE, None)
    if mode == "paper":
        g = D[2, m].copy()
        dg = None if dD is None else dD[1:, 2, m].copy()
        return g, dg
    if mode != "exact":
        raise ValueError(f"planner mode must be one of {PLANNER_MODES}, got {mode!r}")
    # G = D_b^-1 D_bm;  dG/dth = D_b^-1 (dD_bm/dth - dD_b/dth G)
    c = cho_factor(D[b, b], check_finite=False)
    G = cho_solve(c, D[b, m], check_finite=False)
    if dD is None:
        return G[2].copy(), None
    n_j = D.shape[0] - N_BASE
    dg = np.empty((n_j, n_j))
    for j in range(n_j):
        dDj = dD[j + 1]
        dg[j] = cho_solve(c, dDj[b, m] - dDj[b, b] @ G, check_finite=False)[2]
    return G[2].copy(), dg


def projector(g: np.ndarray) -> np.ndarray:
    """Null-space projector ``B = I - g^T g / (g g^T)``, eq. (14).

    Symmetric, idempotent, rank 2, ``g B = 0``.
    """
    return np.eye(g.size) - np.outer(g, g) / (g @ g)


def projector_rate(g: np.ndarray, gdot: np.ndarray) -> np.ndarray:
    """``dB/dt`` for ``B = I - g^T g / n``, ``n = g g^T``.

    ``Bdot = -(gdot^T g + g^T gdot) / n + 2 (g . gdot) g^T g / n^2``.
    """
    n = g @ g
    return -(np.outer(gdot, g) + np.outer(g, gdot)) / n + 2.0 * (g @ gdot) * np.outer(g, g) / n**2


SPATIAL_ROWS = (3, 4, 5)
"""Rows of ``G`` (6 x n) that are ``G_w``: ``w_b = -G_w qd_m`` (theory.md eq. (65))."""
PLANAR_SPATIAL_ROWS = (5,)
"""``G_w``'s only non-zero row on a spatial chain that stays planar (``w_z``; theory.md eq. (66))."""


def spatial_attitude_rows(D: np.ndarray, dD: np.ndarray | None, rows=SPATIAL_ROWS):
    """``G_w`` and ``dG_w/dth_j`` of a spatial robot (theory.md eqs. (65), (67)).

    Parameters
    ----------
    D : ndarray, shape (6 + n, 6 + n)
        Inertia matrix (``SpatialRobot.mass_matrix``).
    dD : ndarray, shape (n, 6 + n, 6 + n) or None
        ``dD/dth_j`` (``SpatialRobot.mass_matrix_partials``); ``None`` skips the derivative.
    rows : tuple of int
        Rows of ``G = D_b^-1 D_bm`` kept: :data:`SPATIAL_ROWS` or :data:`PLANAR_SPATIAL_ROWS`.

    Returns
    -------
    Gw : ndarray, shape (k, n), [-]
    dGw : ndarray, shape (n, k, n) or None
        ``dGw[j] = dG_w/dth_{j+1} = (D_b^-1 (dD_bm/dth - dD_b/dth G))[rows]``, eq. (67).
    """
    b, m = slice(0, 6), slice(6, None)
    rows = list(rows)
    Db = cho_factor(D[b, b], check_finite=False)
    G = cho_solve(Db, D[b, m], check_finite=False)  # eq. (65)
    if dD is None:
        return G[rows], None
    n_j = D.shape[0] - 6
    dG = np.empty((n_j, len(rows), n_j))
    for j in range(n_j):  # eq. (67): dG/dth_j = D_b^-1 (dD_bm/dth_j - dD_b/dth_j G)
        dG[j] = cho_solve(Db, dD[j][b, m] - dD[j][b, b] @ G, check_finite=False)[rows]
    return G[rows], dG


def rows_projector(Gw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P = I - G_w^+ G_w`` and ``G_w^+ = G_w^T (G_w G_w^T)^-1``, theory.md eq. (66).

    Parameters
    ----------
    Gw : ndarray, shape (k, n), full row rank

    Returns
    -------
    P : ndarray, shape (n, n)
        Symmetric, idempotent, rank ``n - k``, ``G_w P = 0``.
    Gp : ndarray, shape (n, k)
        ``G_w^+``.
    """
    Gp = cho_solve(cho_factor(Gw @ Gw.T, check_finite=False), Gw, check_finite=False).T
    return np.eye(Gw.shape[1]) - Gp @ Gw, Gp


def rows_projector_rate(Gp: np.ndarray, Gw_dot: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``Pdot = -G_w^+ Gdot_w P - (G_w^+ Gdot_w P)^T``, theory.md eq. (69).

    Parameters
    ----------
    Gp : ndarray, shape (n, k)
        ``G_w^+``.
    Gw_dot : ndarray, shape (k, n)
        ``dG_w/dt`` along the motion, eq. (68).
    P : ndarray, shape (n, n)
    """
    X = Gp @ Gw_dot @ P
    return -X - X.T


@dataclass
class RNSPlanner:
    """Constant-``xi`` reaction-null-space plan (theory.md §3).

    Parameters
    ----------
    robot : Robot or SpatialRobot
        The robot the plan is made on: the model (theory.md §1.5), which both loops honour; the plant is the loops' own ``robot``.
    xi : array_like, shape (n,), [rad/s]
        Constant null-space parameter ``xi0``.
    mode : {"paper", "exact"}, optional
        The coupling row; default :func:`default_mode` of ``robot`` ("paper"
        on the paper's robot only).  A SpatialRobot has only the exact rows
        ``G_w`` (eqs. (65)-(70)): ``None`` or ``"exact"``.
    accel_limit_deg_s2 : float
        ``(qdd_m)_in`` per joint for the vector-norm check, eq. (15).

    Attributes
    ----------
    rows : tuple of int or None
        Spatial robots: the rows of ``G`` used as ``G_w`` (:data:`SPATIAL_ROWS`,
        or :data:`PLANAR_SPATIAL_ROWS` for a chain that stays planar);
        ``None`` for a planar robot.

    Raises
    ------
    ValueError
        ``mode = "paper"`` on a spatial robot, a ``xi`` that is not one value
        per joint, or too few joints for a null space (n <= 3 in 3-D).
    """

    robot: Robot
    xi: np.ndarray
    mode: str | None = None
    accel_limit_deg_s2: float = DEFAULT_ACCEL_LIMIT_DEG_S2

    def __post_init__(self):
        self.rows = None
        if family(self.robot).spatial:
            self._spatial_setup()
            return
        if self.mode is None:
            self.mode = default_mode(self.robot.params)
        if self.mode not in PLANNER_MODES:
            raise ValueError(f"planner mode must be one of {PLANNER_MODES}, got {self.mode!r}")
        self.xi = np.asarray(self.xi, dtype=float).copy()
        n = self.robot.n_q
        self._q = np.zeros(n)
        self._D = np.empty(n * n)
        self._dD = np.empty((self.robot.n_joints + 1) * n * n)

    def _spatial_setup(self):
        robot, n = self.robot, self.robot.n_joints
        if self.mode is None:
            self.mode = "exact"
        if self.mode == "paper":
            raise ValueError("planner mode 'paper' (row 3 of D_bm, eq. (9)) exists for planar robots only; a spatial "
                             "robot is planned on the exact attitude rows G_w (theory.md eq. (66)): use mode 'exact'")
        if self.mode not in PLANNER_MODES:
            raise ValueError(f"planner mode must be one of {PLANNER_MODES}, got {self.mode!r}")
        self.rows = PLANAR_SPATIAL_ROWS if stays_planar(robot) else SPATIAL_ROWS
        k = len(self.rows)
        if n <= k:
            raise ValueError(
                f"the RNS planner needs more joints than attitude rows: this spatial robot has {n} joint"
                f"{'s' if n != 1 else ''} and {k} attitude row{'s' if k != 1 else ''} (G_w is {k} x {n}), so "
                f"there is no null space (P = 0, no joint can move without turning the base); a spatial arm "
                f"needs at least {k + 1} joints")
        self.xi = np.asarray(self.xi, dtype=float).copy()
        if self.xi.shape != (n,):
            raise ValueError(f"xi: must have {n} values (one per joint), got shape {self.xi.shape}")
        self._q = robot.neutral()
        self._D = np.empty(robot.nv * robot.nv)
        self._dD = np.empty(n * robot.nv * robot.nv)

    def _spatial_rows(self, q_m: np.ndarray, with_partials: bool):
        # G depends on the joint angles only (theory.md §10.2, §10.9), so the base is put at the neutral pose.
        robot, nv = self.robot, self.robot.nv
        self._q[7:] = q_m
        robot.kernels.mass_matrix(self._q, robot.p, self._D)
        dD = None
        if with_partials:
            robot.kernels.mass_matrix_partials(self._q, robot.p, self._dD)
            dD = self._dD.reshape(-1, nv, nv)
        return spatial_attitude_rows(self._D.reshape(nv, nv), dD, self.rows)

    def _matrices(self, q_m: np.ndarray, with_partials: bool):
        # g depends on the joint angles only (theory.md §3), so the base is put at the origin.
        self._q[N_BASE:] = q_m
        self.robot.kernels.mass_matrix(self._q, self.robot.p, self._D)
        D = self._D.reshape(self.robot.n_q, self.robot.n_q)
        if not with_partials:
            return D, None
        self.robot.kernels.mass_matrix_partials(self._q, self.robot.p, self._dD)
        return D, self._dD.reshape(-1, self.robot.n_q, self.robot.n_q)

    def coupling_row(self, q_m: np.ndarray) -> np.ndarray:
        """``g(q_m)``, shape (n,); for a spatial robot ``G_w(q_m)``, shape (k, n) (eq. (65))."""
        if self.rows is not None:
            return self._spatial_rows(q_m, False)[0]
        return attitude_row(*self._matrices(q_m, False), self.mode)[0]

    def rate(self, q_m: np.ndarray) -> np.ndarray:
        """Planned joint rates ``qd_md = B(q_md) xi`` (eq. (14); ``P xi``, eq. (66), in 3-D), shape (n,), [rad/s]."""
        if self.rows is not None:
            return rows_projector(self._spatial_rows(q_m, False)[0])[0] @ self.xi
        return projector(self.coupling_row(q_m)) @ self.xi

    def rate_and_accel(self, q_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``qd_md = B xi`` and ``qdd_md = Bdot xi`` at ``q_md = q_m``.

        In 3-D: ``qd_md = P xi`` and ``qdd_md = Pdot xi`` (eqs. (66)-(70)).

        Returns
        -------
        qd_md : ndarray, shape (n,), [rad/s]
        qdd_md : ndarray, shape (n,), [rad/s^2]
        """
        if self.rows is not None:
            Gw, dGw = self._spatial_rows(q_m, True)
            P, Gp = rows_projector(Gw)
            qd_md = P @ self.xi
            Gw_dot = np.tensordot(qd_md, dGw, axes=1)  # eq. (68): sum_j dG_w/dth_j qd_md,j
            return qd_md, rows_projector_rate(Gp, Gw_dot, P) @ self.xi
        g, dg = attitude_row(*self._matrices(q_m, True), self.mode)
        B = projector(g)
        qd_md = B @ self.xi
        gdot = dg.T @ qd_md  # gdot = sum_j dg/dth_j * qd_md,j
        return qd_md, projector_rate(g, gdot) @ self.xi

    # ------------------------------------------------ Planner protocol
    def initial_state(self, q_m0: np.ndarray) -> np.ndarray:
        """``q_md(0) = q_m(0)`` (theory.md §3)."""
        return np.array(q_m0, dtype=float)

    def derivative(self, t: float, z: np.ndarray) -> np.ndarray:
        """``d q_md / dt = B(q_md) xi``, eq. (14)."""
        return self.rate(z)

    def reference(self, t: float, z: np.ndarray) -> Reference:
        """Desired joint motion at ``q_md = z``."""
        qd_md, qdd_md = self.rate_and_accel(z)
        return Reference(z.copy(), qd_md, qdd_md)

    def check_accel(self, max_abs_accel_deg_s2: np.ndarray, warn: bool = True) -> bool:
        """Vector-norm check, eq. (15): warn if any joint exceeds ``(qdd_m)_in``.

        Parameters
        ----------
        max_abs_accel_deg_s2 : ndarray, shape (3,)
            ``max_t |qdd_md,i|`` over the plan [deg/s^2].
        warn : bool
            Issue a ``UserWarning`` when the limit is exceeded.

        Returns
        -------
        bool
            True when the plan respects the limit.
        """
        ok = bool(np.all(max_abs_accel_deg_s2 <= self.accel_limit_deg_s2))
        if not ok and warn:
            warnings.warn(
                f"RNS plan exceeds (qdd_m)_in = {self.accel_limit_deg_s2} deg/s^2: "
                f"max |qdd_md| = {np.round(max_abs_accel_deg_s2, 6).tolist()} deg/s^2",
                stacklevel=2,
            )
        return ok
