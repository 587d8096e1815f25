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
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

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


@dataclass
class RNSPlanner:
    """Constant-``xi`` reaction-null-space plan (theory.md §3).

    Parameters
    ----------
    robot : Robot
        The robot the plan is made on: the model (theory.md §1), which both
        loops honour; the plant is the loops' own ``robot``.
    xi : array_like, shape (n,), [rad/s]
        Constant null-space parameter ``xi0``.
    mode : {"paper", "exact"}, optional
        The coupling row; default :func:`default_mode` of ``robot`` ("paper"
        on the paper's robot only).
    accel_limit_deg_s2 : float
        ``(qdd_m)_in`` per joint for the vector-norm check, eq. (15).
    """

    robot: Robot
    xi: np.ndarray
    mode: str | None = None
    accel_limit_deg_s2: float = DEFAULT_ACCEL_LIMIT_DEG_S2

    def __post_init__(self):
        if self.mode is None:
            self.mode = default_mode(self.robot.params)
        if self.mode not in PLANNER_MODES:
            raise ValueError(f"planner mode must be one of {PLANNER_MODES}, got {self.mode!r}")
        self.xi = np.asarray(self.xi, dtype=float).copy()
        n = self.robot.n_q
        self._q = np.zeros(n)
        self._D = np.empty(n * n)
        self._dD = np.empty((self.robot.n_joints + 1) * n * n)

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
        """``g(q_m)``, shape (3,)."""
        return attitude_row(*self._matrices(q_m, False), self.mode)[0]

    def rate(self, q_m: np.ndarray) -> np.ndarray:
        """Planned joint rates ``qd_md = B(q_md) xi``, shape (3,), [rad/s]."""
        return projector(self.coupling_row(q_m)) @ self.xi

    def rate_and_accel(self, q_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``qd_md = B xi`` and ``qdd_md = Bdot xi`` at ``q_md = q_m``.

        Returns
        -------
        qd_md : ndarray, shape (3,), [rad/s]
        qdd_md : ndarray, shape (3,), [rad/s^2]
        """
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
