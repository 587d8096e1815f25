"""NFTSM controller with double-power reaching law and adaptive dead-zone compensator.

Joint-space form on the reduced dynamics ``D* qdd_m + h* = tau``
(theory.md eq. (40); the resolved law of §4).  With ``e = q_m - q_md``,
``ed = qd_m - qd_md`` and ``sig(x)^a = |x|^a sgn(x)`` elementwise::

    s     = e + alpha^-1 sig(e)^g1 + beta^-1 sig(ed)^g2                  eq. (23)
    R     = (mu1 |s|^r1 + mu2 |s|^r2) (2 + 2 max(|e|, |ed|)) sgn(s)      eq. (30)
    u1    = h* + D* [qdd_md - beta g2^-1 sig(ed)^(2-g2) (1 + alpha^-1 g1 |e|^(g1-1)) - R]   eq. (32)
    Gamma = diag(beta^-1 g2 |ed|^(g2-1)),  sigma = D*^-1 Gamma s          eq. (45)
    u2    = -sgn(sigma) delta_hat            (ADC on; 0 when off)         eq. (45)
    u     = k^-1 (u1 + u2)
    delta_hat_{k+1} = delta_hat_k + h eps |sigma_k|                       eq. (33)

The same laws act on a spatial robot's n joints (theory.md §10.8):
the measured joints are ``q[7:]``, ``qd[6:]`` and ``D*, h*``
eliminate the 6-DoF base (:meth:`~spacerobot.model.spatial_robot.SpatialRobot.reduced_dynamics`, the same
``reduce_to_joints``); :func:`spacerobot.model.family.family` gives the offsets.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from .._validate import check_positive_vector, check_scalar
from ..model.family import family
from ..model.robot import Robot, reduce_to_joints
from .protocols import Reference


def sig(x: np.ndarray, a: float) -> np.ndarray:
    """``|x|^a sgn(x)`` elementwise (NaN stays NaN)."""
    return np.abs(x) ** a * np.sign(x)



PAPER_EPSILON = 0.5
"""The paper's ADC adaptation rate epsilon, eq. (33), tuned on its robot."""

PAPER_LIGHTEST_REDUCED_INERTIA = 2.839258
"""The smallest diagonal entry of the paper robot's reduced inertia ``D*`` at the paper's initial pose [kg m^2]
(joint 3, 2.8392589 kg m^2; theory.md §9): the joint the paper's epsilon was tuned on that reacts most to it.
Cut down in the 7th digit so that this joint's own bound, eq. (33a), is not below 0.5
(``tests/test_gain_transfer.py`` recomputes it from the kernels)."""


def per_joint(value, n: int, name: str) -> np.ndarray:
    """``value`` as ``n`` positive numbers: one number is every joint's; raises ``ValueError`` naming ``name``."""
    if np.ndim(value) == 0:
        return np.full(n, check_scalar(value, name, 0.0))
    v = check_positive_vector(value, None, name)
    if v.size != n:
        raise ValueError(f"{name}: must have {n} values (one per joint) or one, got {v.size}")
    return v


def epsilon_bound(reduced_inertia_diag) -> np.ndarray:
    """The largest adaptation rate per joint that adapts no faster than the paper's law, eq. (33a).

    ``delta_hat`` moves joint i's acceleration at ``epsilon_i |sigma_i| / D*_ii`` with
    ``sigma_i = (D*^-1 Gamma s)_i``, so at the same error state a joint's adaptation acts in proportion to
    ``epsilon_i / D*_ii^2``.  Holding that at the paper's value for its most sensitive joint gives
    ``epsilon_i <= 0.5 (D*_ii / 2.839258 kg m^2)^2``.

    Parameters
    ----------
    reduced_inertia_diag : array_like, shape (n,)
        ``D*_ii`` at the initial pose [kg m^2].

    Returns
    -------
    ndarray, shape (n,)
    """
    d = np.asarray(reduced_inertia_diag, dtype=float)
    return PAPER_EPSILON * (d / PAPER_LIGHTEST_REDUCED_INERTIA) ** 2


def transferred_epsilon(reduced_inertia_diag) -> tuple:
    """The default adaptation rate of a robot: the paper's 0.5, lowered to :func:`epsilon_bound` on a joint
    lighter than the paper's lightest, eq. (33a).  On the paper's robot every joint keeps 0.5.

    Parameters
    ----------
    reduced_inertia_diag : array_like, shape (n,)
        ``D*_ii`` at the initial pose [kg m^2].

    Returns
    -------
    tuple of n float
        Each cut down to 4 significant digits (the value is a rule, not a tuned number, and written so it
        reads as one), never above its bound.
    """
    return tuple(_down_to_4_digits(min(PAPER_EPSILON, b)) for b in epsilon_bound(reduced_inertia_diag).tolist())


def _down_to_4_digits(x: float) -> float:
    """The largest number of 4 significant digits not above ``x > 0``."""
    scale = 10.0 ** (math.floor(math.log10(x)) - 3)
    r = float(f"{math.floor(x / scale) * scale:.4g}")
    while r > x:
        r = float(f"{r - scale:.4g}")
    return r


@dataclass(frozen=True)
class NFTSMGains:
    """Gains of the NFTSM + ADC law (theory.md §9).

    Attributes
    ----------
    alpha, beta : tuple of n float, > 0
        Surface weights, eq. (23).
    gamma1, gamma2 : float
        Exponents ``p/q`` on e and ``m/n`` on ed; ``1 < gamma2 < 2``,
        ``gamma1 > gamma2`` (theory.md §9).
    mu1, mu2 : tuple of n float, > 0
        Reaching-law coefficients, eq. (30) [rad/s^2].
    r1, r2 : float
        Reaching-law powers, ``r1 > 1``, ``0 < r2 < 1``.
    epsilon : float or tuple of n float, > 0
        ADC adaptation rate per joint, eq. (33); one number is every joint's.
        A config that leaves it unset gets :func:`transferred_epsilon` of the
        robot (the paper's 0.5, lowered on joints lighter than the paper's).
    delta_hat0 : tuple of n float, >= 0
        Initial dead-zone bound estimate [N m].
    adc : bool
        Adaptive dead-zone compensator on (u2 applied, delta_hat adapted).
    boundary_layer : float, >= 0
        ``phi``, in the unit of ``sigma = D*^-1 Gamma s``: ``sgn(sigma)``
        becomes ``sat(sigma / phi)`` when > 0.  ``|sigma|`` is about 1e-4
        in the paper case, so a layer of that order smooths the switching.

    Raises
    ------
    ValueError
        At construction, naming the field, for any value out of range
        (the config reports the same message behind ``controller.``).

    Notes
    -----
    ``Gamma = beta^-1 g2 |ed|^(g2 - 1)`` needs no floor: ``g2 - 1 > 0``, so
    ``Gamma -> 0`` as ``ed -> 0`` and ``sigma`` stays finite (theory.md eq. (45): the law is nonsingular).
    """

    alpha: tuple = (2.0, 2.0, 2.0)
    beta: tuple = (5.0, 4.5, 5.0)
    gamma1: float = 5.0 / 3.0
    gamma2: float = 11.0 / 9.0
    mu1: tuple = (2.0, 2.0, 2.0)
    mu2: tuple = (2.0, 2.0, 2.0)
    r1: float = 5.0 / 3.0
    r2: float = 3.0 / 5.0
    epsilon: float | tuple = 0.5
    delta_hat0: tuple = (50.0, 50.0, 20.0)
    adc: bool = True
    boundary_layer: float = 0.0

    def __post_init__(self):
        vectors = {}
        for name in ("alpha", "beta", "mu1", "mu2"):
            vectors[name] = check_positive_vector(getattr(self, name), None, name)
        vectors["delta_hat0"] = check_positive_vector(self.delta_hat0, None, "delta_hat0", allow_zero=True)
        n = vectors["alpha"].size
        vectors["epsilon"] = per_joint(self.epsilon, n, "epsilon")
        for name, v in vectors.items():
            if v.size != n:
                raise ValueError(f"{name}: must have {n} values like alpha, got {v.size}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        gamma2 = check_scalar(self.gamma2, "gamma2", 1.0, 2.0)
        gamma1 = check_scalar(self.gamma1, "gamma1", gamma2)
        scalars = {
            "gamma1": gamma1,
            "gamma2": gamma2,
            "r1": check_scalar(self.r1, "r1", 1.0),
            "r2": check_scalar(self.r2, "r2", 0.0, 1.0),
            "boundary_layer": check_scalar(self.boundary_layer, "boundary_layer", 0.0, low_open=False),
        }
        for name, v in scalars.items():
            object.__setattr__(self, name, v)
        if not isinstance(self.adc, (bool, np.bool_)):
            raise ValueError(f"adc: must be true or false, got {self.adc!r}")


class _JointSpaceLaw:
    """What every built-in law shares: the model, the gains, the slopes k and ``D*, h*`` at a state."""

    def __init__(self, robot: Robot, gains, k):
        self.robot, self.gains = robot, gains
        self.k = np.asarray(k, dtype=float)
        fam = family(robot)
        self._bq, self._bv, self._nv = fam.base_q, fam.base_v, fam.n_v  # joints q[bq:], qd[bv:]
        n = fam.n_v
        self._D, self._h = np.empty(n * n), np.empty(n)

    def initial_state(self) -> np.ndarray:
        """``delta_hat(0)``, shape (n,), [N m]."""
        return np.array(self.gains.delta_hat0, dtype=float)

    def reduced(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """``D*, h*`` of the model at ``(q, qd)`` (theory.md eq. (40); §10.8 with a 6-DoF base), unchecked fast path."""
        self.robot.kernels.mass_bias(q, qd, self.robot.p, self._D, self._h)
        return reduce_to_joints(self._D.reshape(self._nv, -1), self._h, n_base=self._bv)


class NFTSMController(_JointSpaceLaw):
    """The built-in controller, implementing the Controller protocol.

    Parameters
    ----------
    robot : Robot or SpatialRobot
        Model used for ``D*`` and ``h*`` (the plant's own, in the paper case).
    gains : NFTSMGains
    k : array_like, shape (n,)
        Dead-zone slopes assumed by the law; ``u = k^-1 (u1 + u2)``.

    Notes
    -----
    Only joint inputs are produced; the base is never actuated.
    """

    def __init__(self, robot: Robot, gains: NFTSMGains, k=(1.0, 1.0, 1.0)):
        _JointSpaceLaw.__init__(self, robot, gains, k)
        g = gains
        self._alpha, self._beta = np.asarray(g.alpha, float), np.asarray(g.beta, float)
        self._mu1, self._mu2 = np.asarray(g.mu1, float), np.asarray(g.mu2, float)

    def law(self, q, qd, ref: Reference, delta_hat):
        """Evaluate the law; returns ``(u, u1, u2, s, sigma)``, each shape (n,)."""
        g = self.gains
        D_star, h_star = self.reduced(q, qd)
        e = q[self._bq:] - ref.q_md
        ed = qd[self._bv:] - ref.qd_md
        ae, aed = np.abs(e), np.abs(ed)
        s = e + sig(e, g.gamma1) / self._alpha + sig(ed, g.gamma2) / self._beta
        a_s = np.abs(s)
        R = (self._mu1 * a_s**g.r1 + self._mu2 * a_s**g.r2) * (2.0 + 2.0 * np.maximum(ae, aed)) * np.sign(s)
        # beta g2^-1 sig(ed)^(2-g2) (1 + alpha^-1 g1 |e|^(g1-1)): the N^-1 F term without singularity
        cancel = self._beta / g.gamma2 * sig(ed, 2.0 - g.gamma2) * (1.0 + g.gamma1 / self._alpha * ae ** (g.gamma1 - 1.0))
        u1 = h_star + D_star @ (ref.qdd_md - cancel - R)
        Gamma = g.gamma2 / self._beta * aed ** (g.gamma2 - 1.0)  # eq. (45); 0 at ed = 0 since g2 > 1
        sigma = cho_solve(cho_factor(D_star, check_finite=False), Gamma * s, check_finite=False)
        if g.adc:
            switch = np.clip(sigma / g.boundary_layer, -1.0, 1.0) if g.boundary_layer > 0 else np.sign(sigma)
            u2 = -switch * delta_hat
        else:
            u2 = np.zeros_like(u1)
        return (u1 + u2) / self.k, u1, u2, s, sigma

    def __call__(self, t, q, qd, ref: Reference, z, h):
        """Controller protocol: ``(u, delta_hat_next)``; discrete ADC update, theory.md eq. (33).

        ``last_parts`` holds ``(u_eq, u_sw, s, sigma)`` of the call (u1, u2, s, sigma).
        """
        u, u1, u2, s, sigma = self.law(q, qd, ref, z)
        self.last_parts = (u1, u2, s, sigma)
        z_next = z + h * np.asarray(self.gains.epsilon) * np.abs(sigma) if self.gains.adc else z.copy()
        return u, z_next


DZ_INVERSES = ("none", "switching", "smooth")
"""Dead-zone inverses of the baseline laws, theory.md §4."""


@dataclass(frozen=True)
class BaselineGains:
    """Gains of the baseline laws on the reduced dynamics (theory.md §4).

    Attributes
    ----------
    lam : tuple of n float, > 0
        ``Lambda`` of the sliding variable ``s = ed + Lambda e`` [1/s].
    dz_inverse : {"none", "switching", "smooth"}
        ``u_dz = 0``, ``-delta_hat sgn(s)`` or ``-delta_hat tanh(s / width)``.
    width : float, > 0
        ``w`` of the smooth inverse [rad/s].
    delta_hat0 : tuple of n float, >= 0
        The dead-zone bound used by the inverse (initial value if adapted) [N m].
    adapt : bool
        Adapt ``delta_hat`` by eq. (33) with ``|s|``: ``delta_hat += h epsilon |s|``.
    epsilon : float or tuple of n float, > 0
        Adaptation rate per joint; one number is every joint's.

    Notes
    -----
    ``u_dz = +delta_hat sgn(ed + Lambda e)`` (as first specified) would, with
    ``e = q_m - q_md``, push the error further, so the laws here use
    ``-delta_hat sgn(s)``, the sign of the NFTSM's ``u2 = -sgn(sigma) delta_hat``
    (theory.md eq. (49); tests/test_baseline_laws.py shows the difference).
    """

    lam: tuple = (2.0, 2.0, 2.0)
    dz_inverse: str = "switching"
    width: float = 0.01
    delta_hat0: tuple = (50.0, 50.0, 20.0)
    adapt: bool = False
    epsilon: float | tuple = 0.5

    def _check_common(self) -> int:
        lam = check_positive_vector(self.lam, None, "lam")
        dh = check_positive_vector(self.delta_hat0, None, "delta_hat0", allow_zero=True)
        if dh.size != lam.size:
            raise ValueError(f"delta_hat0: must have {lam.size} values like lam, got {dh.size}")
        object.__setattr__(self, "lam", tuple(float(x) for x in lam))
        object.__setattr__(self, "delta_hat0", tuple(float(x) for x in dh))
        if self.dz_inverse not in DZ_INVERSES:
            raise ValueError(f"dz_inverse: must be one of {', '.join(DZ_INVERSES)}, got {self.dz_inverse!r}")
        object.__setattr__(self, "width", check_scalar(self.width, "width", 0.0))
        object.__setattr__(self, "epsilon", tuple(float(x) for x in per_joint(self.epsilon, lam.size, "epsilon")))
        if not isinstance(self.adapt, (bool, np.bool_)):
            raise ValueError(f"adapt: must be true or false, got {self.adapt!r}")
        return lam.size

    def _vector(self, name: str, n: int) -> None:
        v = check_positive_vector(getattr(self, name), None, name)
        if v.size != n:
            raise ValueError(f"{name}: must have {n} values like lam, got {v.size}")
        object.__setattr__(self, name, tuple(float(x) for x in v))


@dataclass(frozen=True)
class ComputedTorqueGains(BaselineGains):
    """Computed torque with a dead-zone inverse (theory.md §4).

    Attributes
    ----------
    kp : tuple of n float, > 0
        ``K_p`` [1/s^2].
    kd : tuple of n float, > 0
        ``K_d`` [1/s].
    """

    kp: tuple = (4.0, 4.0, 4.0)
    kd: tuple = (4.0, 4.0, 4.0)

    def __post_init__(self):
        n = self._check_common()
        self._vector("kp", n)
        self._vector("kd", n)


@dataclass(frozen=True)
class SMCGains(BaselineGains):
    """Linear sliding-mode control with a boundary layer and a dead-zone inverse (theory.md §4).

    Attributes
    ----------
    reach_gain : tuple of n float, > 0
        ``K`` of the reaching term ``-K sat(s / phi)`` [rad/s^2].
    phi : float, > 0
        Boundary layer of the reaching term [rad/s].
    """

    reach_gain: tuple = (0.05, 0.05, 0.05)
    phi: float = 0.01

    def __post_init__(self):
        n = self._check_common()
        self._vector("reach_gain", n)
        object.__setattr__(self, "phi", check_scalar(self.phi, "phi", 0.0))


class BaselineController(_JointSpaceLaw):
    """Computed torque or linear SMC on the reduced dynamics (theory.md §4), Controller protocol.

    With ``s = ed + Lambda e``::

        computed torque: u = k^-1 [D* (qdd_md - K_d ed - K_p e) + h* + u_dz]
        linear SMC:      u = k^-1 [D* (qdd_md - Lambda ed - K sat(s / phi)) + h* + u_dz]
        u_dz = 0 | -delta_hat sgn(s) | -delta_hat tanh(s / w)
        delta_hat_{k+1} = delta_hat_k + h epsilon |s_k|      (when adapted)

    Parameters
    ----------
    robot : Robot or SpatialRobot
        The controller's model.
    gains : ComputedTorqueGains or SMCGains
    k : array_like, shape (n,)
        Dead-zone slopes assumed by the law.
    """

    def __init__(self, robot: Robot, gains: BaselineGains, k=(1.0, 1.0, 1.0)):
        if not isinstance(gains, (ComputedTorqueGains, SMCGains)):
            raise ValueError(f"gains: must be ComputedTorqueGains or SMCGains, got {type(gains).__name__}")
        _JointSpaceLaw.__init__(self, robot, gains, k)

    def law(self, q, qd, ref: Reference, delta_hat):
        """Evaluate the law; returns ``(u, u_eq, u_sw, s)``, each shape (n,)."""
        g = self.gains
        D_star, h_star = self.reduced(q, qd)
        e, ed = q[self._bq:] - ref.q_md, qd[self._bv:] - ref.qd_md
        lam = np.asarray(g.lam)
        s = ed + lam * e
        if isinstance(g, ComputedTorqueGains):
            u_eq = h_star + D_star @ (ref.qdd_md - np.asarray(g.kd) * ed - np.asarray(g.kp) * e)
            u_reach = np.zeros_like(u_eq)
        else:
            u_eq = h_star + D_star @ (ref.qdd_md - lam * ed)
            u_reach = D_star @ (-np.asarray(g.reach_gain) * np.clip(s / g.phi, -1.0, 1.0))
        if g.dz_inverse == "switching":
            u_dz = -delta_hat * np.sign(s)
        elif g.dz_inverse == "smooth":
            u_dz = -delta_hat * np.tanh(s / g.width)
        else:
            u_dz = np.zeros_like(s)
        u_sw = u_reach + u_dz
        return (u_eq + u_sw) / self.k, u_eq, u_sw, s

    def __call__(self, t, q, qd, ref: Reference, z, h):
        """Controller protocol: ``(u, delta_hat_next)``; ``last_parts`` is ``(u_eq, u_sw, s, s)``."""
        u, u_eq, u_sw, s = self.law(q, qd, ref, z)
        self.last_parts = (u_eq, u_sw, s, s)
        z_next = z + h * np.asarray(self.gains.epsilon) * np.abs(s) if self.gains.adapt else z.copy()
        return u, z_next
