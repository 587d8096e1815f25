"""The two robot families, told apart in one place (docs/theory.md §10.10).

The loops, planners and laws ask :func:`family` for the sizes that differ
between a planar :class:`~spacerobot.model.robot.Robot` and a spatial
:class:`~spacerobot.model.spatial_robot.SpatialRobot` instead of testing types
everywhere::

                      planar                    spatial
    q                 [x0, y0, th0, th]         [r0 (3), quat (x, y, z, w), th]
    qd / v            [xd0, yd0, thd0, thd]     [v_b (3), w_b (3), thd]
    base_q, base_v    3, 3                      7, 6
    momentum          [p_x, p_y, L] (3)         [p (3), L (3)] inertial (6)
    attitude rows     row 3 of G (1)            rows 4-6 of G = G_w (3)

``G = D_b^-1 D_bm`` is the zero-momentum coupling (theory.md eq. (43);
eq. (65) for the spatial base).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Family:
    """Sizes of one robot's coordinates.

    Attributes
    ----------
    spatial : bool
        A 6-DoF base (theory.md §10) rather than a planar 3-DoF one.
    n_joints : int
        ``n``.
    base_q, base_v : int
        Base entries of the configuration ``q`` and of the velocity ``qd``:
        3, 3 (planar) or 7, 6 (spatial).  The joints are ``q[base_q:]``,
        ``qd[base_v:]``.
    n_q, n_v : int
        ``base_q + n`` and ``base_v + n``.
    n_momentum : int
        Entries of the recorded momentum: 3 (``[p_x, p_y, L]``) or 6 (``[p; L]``).
    attitude : slice
        The rows of ``G = D_b^-1 D_bm`` that give the base angular velocity,
        ``w = -G[attitude] qd_m``: ``slice(2, 3)`` or ``slice(3, 6)``.
    """

    spatial: bool
    n_joints: int
    base_q: int
    base_v: int
    n_momentum: int
    attitude: slice

    @property
    def n_q(self) -> int:
        return self.base_q + self.n_joints

    @property
    def n_v(self) -> int:
        return self.base_v + self.n_joints

    @property
    def attitude_rows(self) -> int:
        """1 (planar) or 3 (spatial)."""
        return self.attitude.stop - self.attitude.start


def is_spatial(robot) -> bool:
    """``robot`` is a :class:`~spacerobot.model.spatial_robot.SpatialRobot` (6-DoF base)."""
    from .spatial_robot import SpatialRobot

    return isinstance(robot, SpatialRobot)


def family(robot) -> Family:
    """The :class:`Family` sizes of a planar ``Robot`` or a ``SpatialRobot``.

    Parameters
    ----------
    robot : Robot or SpatialRobot

    Raises
    ------
    ValueError
        For any other object, naming its type.
    """
    n = robot.n_joints if hasattr(robot, "n_joints") else None
    key = (type(robot), n)  # the answer depends on the type and the length only
    fam = _FAMILIES.get(key) if type(n) is int else None
    if fam is not None:
        return fam
    from .robot import Robot

    if is_spatial(robot):
        fam = Family(True, n, 7, 6, 6, slice(3, 6))
    elif isinstance(robot, Robot):
        fam = Family(False, n, 3, 3, 3, slice(2, 3))
    else:
        raise ValueError(f"robot must be a Robot or a SpatialRobot, got {type(robot).__name__}")
    if type(n) is int and len(_FAMILIES) < FAMILY_CACHE:
        _FAMILIES[key] = fam
    return fam


FAMILY_CACHE = 256
"""``(robot type, n_joints)`` pairs :func:`family` remembers (a frozen :class:`Family` each; a sweep asks for
the same one three times a case)."""
_FAMILIES: dict = {}


PLANAR_TOL = 1e-12
"""Relative size below which an out-of-plane parameter counts as zero in :func:`stays_planar`."""


def stays_planar(robot) -> bool:
    """A spatial chain that stays planar: every joint axis along the base z axis, every offset in the x-y plane, every inertia aligned with z.

    Then the joints couple only to ``v_x, v_y, w_z`` of the base (theory.md
    §10.10): rows ``v_z, w_x, w_y`` of ``G = D_b^-1 D_bm``
    vanish identically and only the z row of ``G_w`` is an attitude row
    (theory.md eq. (66)).  Read from the kernels' parameter array
    (derive/spatial.py, aligned frames): joint rotations ``R_i`` keep z
    (``R_02 = R_12 = R_20 = R_21 = 0``), joint offsets ``p_z = 0``, first
    moments ``h_z = 0`` and inertia products ``I_xz = I_yz = 0`` for the base
    and every link, each to :data:`PLANAR_TOL` of the largest of its kind.
    ``False`` for a planar :class:`~spacerobot.model.robot.Robot` (not a spatial chain).
    """
    if not is_spatial(robot):
        return False
    p = dict(zip(robot.kernels.param_names, robot.p))
    n = robot.n_joints

    def small(names, scale_names):
        scale = max([abs(p[s]) for s in scale_names] + [1e-300])
        return all(abs(p[k]) <= PLANAR_TOL * scale for k in names)

    rot = [f"R{i}_{ab}" for i in range(1, n + 1) for ab in ("02", "12", "20", "21")]
    offs = [f"p{i}_z" for i in range(1, n + 1)]
    moments = [f"hz{i}" for i in range(n + 1)]
    products = [f"I{c}{i}" for i in range(n + 1) for c in ("xz", "yz")]
    return (small(rot, ["R1_22"])
            and small(offs, [f"p{i}_{c}" for i in range(1, n + 1) for c in "xyz"])
            and small(moments, [f"h{c}{i}" for i in range(n + 1) for c in "xyz"])
            and small(products, [f"I{c}{i}" for i in range(n + 1) for c in ("xx", "yy", "zz")]))


def relative_quaternions(quat: np.ndarray) -> np.ndarray:
    """``conj(quat_0) (x) quat_k`` per row, the quaternion (x, y, z, w) of ``R0(0)^T R0(t_k)``, scalar made >= 0.

    Parameters
    ----------
    quat : ndarray, shape (m, 4)
        Base quaternions (x, y, z, w), unit norm; row 0 is the reference.

    Returns
    -------
    ndarray, shape (m, 4)
    """
    quat = np.asarray(quat, float)
    if quat.shape[0] == 0:
        return quat.copy()
    av, aw = -quat[0, :3], quat[0, 3]  # the conjugate of quat_0
    bv, bw = quat[:, :3], quat[:, 3]
    v = aw * bv + bw[:, None] * av + np.cross(av, bv)
    w = aw * bw - bv @ av
    out = np.column_stack([v, w])
    out[w < 0] *= -1.0  # the same rotation; keeps the angle in [0, pi]
    return out


def attitude_angle(quat: np.ndarray) -> np.ndarray:
    """Angle of ``R0(0)^T R0(t)`` per row [rad], in [0, pi] (the spatial base attitude deviation).

    ``2 atan2(|v|, w)`` of :func:`relative_quaternions`, accurate for small angles too (no arccos of a
    number near 1).
    """
    d = relative_quaternions(quat)
    return 2.0 * np.arctan2(np.linalg.norm(d[:, :3], axis=1), d[:, 3])


def attitude_deviation(robot, q: np.ndarray) -> np.ndarray:
    """The base attitude deviation of recorded configurations [rad], shape (m,): the base-kind hook's Python form.

    Planar ``|th0(t) - th0(0)|``; spatial the angle of ``R0(0)^T R0(t)`` in [0, pi]
    (:func:`~spacerobot.model.family.attitude_angle`).  The compiled loop records the same per row
    (``attitude_deviation`` in engine_chain.h, ``SimResult.attitude``);
    tests/test_attitude_hook.py holds the two together.

    Parameters
    ----------
    robot : Robot or SpatialRobot
    q : ndarray, shape (m, n_q)
        Row 0 is the reference (the initial configuration).
    """
    q = np.asarray(q, float)
    if q.shape[0] == 0:
        return np.zeros(0)
    if family(robot).spatial:
        return attitude_angle(q[:, 3:7])
    return np.abs(q[:, 2] - q[0, 2])
