"""Physical parameters of a spatial free-floating chain (docs/theory.md §10.4, §10.5).

A base body and n revolute links in series.  Each link is given as URDF gives
it: the joint origin (xyz, rpy) in the parent link's frame, a unit axis in the
link's own frame, and the link's mass, CoM and inertia tensor about the CoM in
the link frame.  :meth:`~spacerobot.model.spatial_params.SpatialParams.as_array` turns them into the kernels'
run-time array (derive/spatial.py): a new robot with the same n needs no
re-derive.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import check_vector, show
from .params import has_motion_limits, set_joint_limits

INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
"""Order of the six inertia values (URDF's attribute names)."""


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``, shape (3, 3)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp_, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
            [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
            [-sp_, cp * sr, cp * cr],
        ]
    )


def inertia_matrix(six) -> np.ndarray:
    """The symmetric 3x3 tensor of ``(ixx, ixy, ixz, iyy, iyz, izz)``."""
    xx, xy, xz, yy, yz, zz = (float(v) for v in six)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def inertia_six(I: np.ndarray) -> tuple:
    """``(ixx, ixy, ixz, iyy, iyz, izz)`` of a 3x3 tensor."""
    return (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2])


TRIANGLE_RTOL = 1e-9
"""Relative tolerance of the triangle inequality of the principal moments (:func:`triangle_violation`)."""


def triangle_violation(six) -> str | None:
    """Why a positive definite inertia is not a rigid body's, or ``None`` if it is.

    A rigid body's principal moments satisfy ``I1 + I2 >= I3`` for every
    permutation; only the largest moment ``I3`` against the two others can
    fail.  Equality holds for a flat lamina (and a rod), and the moments are
    found by an eigen-decomposition whose rounding is some 1e-16 of the
    largest one, so a shortfall up to :data:`TRIANGLE_RTOL` times ``I3`` is
    taken as equality: a lamina is accepted, a body short by more than
    rounding is not.

    Parameters
    ----------
    six : sequence of 6 float
        ``(ixx, ixy, ixz, iyy, iyz, izz)``, positive definite.

    Returns
    -------
    str or None
        ``principal moments A, B, C break the triangle inequality A + B >= C``.
    """
    i1, i2, i3 = np.linalg.eigvalsh(inertia_matrix(six))
    if i1 + i2 >= i3 * (1.0 - TRIANGLE_RTOL):
        return None
    a, b, c = (f"{float(v):.6g}" for v in (i1, i2, i3))
    return (f"principal moments {a}, {b}, {c} break the triangle inequality {a} + {b} >= {c} "
            "(no rigid body has them)")


def axis_alignment(axis) -> np.ndarray:
    """A rotation ``Ra`` with ``Ra e_z = axis`` (the minimal one; a half turn about x for ``-e_z``).

    The kernels turn every joint about the z axis of an aligned frame
    (derive/spatial.py); ``Ra`` is that frame in the link frame.
    """
    a = np.asarray(axis, float)
    c = a[2]
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.array([-a[1], a[0], 0.0])  # e_z x a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def _vec(value, size, name):
    return tuple(float(v) for v in check_vector(value, size, name))


@dataclass(frozen=True)
class SpatialBody:
    """A rigid body in its own frame.

    Parameters
    ----------
    mass : float, [kg]
        > 0.
    com : sequence of 3 float, [m]
        CoM in the body frame.
    inertia : sequence of 6 float, [kg m^2]
        ``(ixx, ixy, ixz, iyy, iyz, izz)`` about the CoM, body-frame axes;
        positive definite, principal moments satisfying the triangle
        inequality (:func:`triangle_violation`).
    """

    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (1.0, 0.0, 0.0, 1.0, 0.0, 1.0)

    def __post_init__(self):
        m = float(self.mass)
        if not (math.isfinite(m) and m > 0):
            raise ValueError(f"mass must be a finite number > 0, got {show(m)}")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", _vec(self.com, 3, "com"))
        object.__setattr__(self, "inertia", _vec(self.inertia, 6, "inertia"))
        eig = np.linalg.eigvalsh(inertia_matrix(self.inertia))
        if not eig[0] > 0:
            raise ValueError(f"inertia {self.inertia} is not positive definite (eigenvalues {', '.join(f'{e:.6g}' for e in eig)})")
        why = triangle_violation(self.inertia)
        if why is not None:
            raise ValueError(f"inertia {self.inertia}: {why}")


@dataclass(frozen=True)
class SpatialLink(SpatialBody):
    """A revolute joint and the link it moves.

    Parameters
    ----------
    mass, com, inertia
        As :class:`SpatialBody`, in the link frame.
    origin_xyz : sequence of 3 float, [m]
        Joint (and link-frame) origin in the parent link's frame.
    origin_rpy : sequence of 3 float, [rad]
        Its orientation, URDF roll-pitch-yaw (ignored if ``origin_rotation`` is given).
    axis : sequence of 3 float
        Joint axis in the link frame; normalised (must not be zero).
    origin_rotation : 3x3 array_like, optional
        The orientation as a rotation matrix (link frame -> parent frame).
    """

    origin_xyz: tuple = (0.0, 0.0, 0.0)
    origin_rpy: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, 1.0)
    origin_rotation: tuple | None = None

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "origin_xyz", _vec(self.origin_xyz, 3, "origin_xyz"))
        object.__setattr__(self, "origin_rpy", _vec(self.origin_rpy, 3, "origin_rpy"))
        axis = np.array(_vec(self.axis, 3, "axis"))
        norm = float(np.linalg.norm(axis))
        if not norm > 1e-9:
            raise ValueError(f"axis must not be zero, got {show(axis)}")
        object.__setattr__(self, "axis", tuple(axis / norm))
        R = rpy_matrix(self.origin_rpy) if self.origin_rotation is None else np.asarray(self.origin_rotation, float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("origin_rotation must be a 3x3 rotation matrix")
        object.__setattr__(self, "origin_rotation", tuple(map(tuple, R)))


@dataclass(frozen=True)
class SpatialParams:
    """A free-floating base and n = 1..7 revolute links (theory.md §10).

    Parameters
    ----------
    base : SpatialBody
        The base, in the base frame (the frame of r0, quat and v_b, w_b).
    links : sequence of SpatialLink
        Links 1..n, each placed in the previous link's frame.
    tip_xyz, tip_rpy : sequence of 3 float, optional
        The end-effector frame in link n's frame [m, rad]; default its origin.
    tip_rotation : 3x3 array_like, optional
        That frame's orientation as a matrix (overrides ``tip_rpy``).
    tip_body : SpatialBody, optional
        A rigid payload or gripper fixed in the end-effector frame (its CoM and
        inertia given in that frame); lumped into link n by
        :meth:`lumped_links` (3-D parallel-axis rule), its mass kept.
    joint_lower, joint_upper : float or sequence of n float, [rad], optional
        Joint-angle limits ``lower_i < th_i < upper_i`` (URDF ``<limit lower
        upper>``); default ``-inf`` / ``+inf`` (none).  As
        :class:`~spacerobot.model.params.RobotParams`' (same checks, same
        messages): a plan that leaves them is refused and a run that leaves
        them ends with status ``"limit"`` (docs/theory.md eqs. (56), (57)).
    joint_velocity : float or sequence of n float, [rad/s], optional
        ``|thd_i| <= joint_velocity_i`` (URDF ``<limit velocity>``), > 0; default ``inf``.
    joint_effort : float or sequence of n float, [N m], optional
        The actuator bound (URDF ``<limit effort>``), > 0; default ``inf``.

    Notes
    -----
    Fixed-joint children of a URDF are lumped by the loader
    (:mod:`spacerobot.model.spatial_urdf`) with the same rule, :func:`~spacerobot.model.spatial_params.combine`.
    """

    base: SpatialBody
    links: tuple
    tip_xyz: tuple = (0.0, 0.0, 0.0)
    tip_rpy: tuple = (0.0, 0.0, 0.0)
    tip_body: SpatialBody | None = None
    tip_rotation: tuple | None = None
    joint_lower: tuple | float | None = None
    joint_upper: tuple | float | None = None
    joint_velocity: tuple | float | None = None
    joint_effort: tuple | float | None = None
    n_links: int = field(init=False)

    def __post_init__(self):
        if not isinstance(self.base, SpatialBody):
            raise ValueError(f"base must be a SpatialBody, got {type(self.base).__name__}")
        links = tuple(self.links)
        if not links or not all(isinstance(l, SpatialLink) for l in links):
            raise ValueError("links must be a non-empty sequence of SpatialLink")
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "tip_xyz", _vec(self.tip_xyz, 3, "tip_xyz"))
        object.__setattr__(self, "tip_rpy", _vec(self.tip_rpy, 3, "tip_rpy"))
        R = rpy_matrix(self.tip_rpy) if self.tip_rotation is None else np.asarray(self.tip_rotation, float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("tip_rotation must be a 3x3 rotation matrix")
        object.__setattr__(self, "tip_rotation", tuple(map(tuple, R)))
        if self.tip_body is not None and not isinstance(self.tip_body, SpatialBody):
            raise ValueError(f"tip_body must be a SpatialBody or None, got {type(self.tip_body).__name__}")
        object.__setattr__(self, "n_links", len(links))
        set_joint_limits(self, len(links), "joints")

    @property
    def has_motion_limits(self) -> bool:
        """Some joint has a finite angle or rate limit (as :attr:`~spacerobot.model.params.RobotParams.has_motion_limits`)."""
        return has_motion_limits(self)

    @property
    def total_mass(self) -> float:
        """Sum of every mass, the tip body's included [kg]."""
        return math.fsum([self.base.mass] + [l.mass for l in self.links] + ([self.tip_body.mass] if self.tip_body else []))

    def lumped_links(self) -> tuple:
        """``links`` with the tip body lumped into link n (unchanged without one)."""
        if self.tip_body is None:
            return self.links
        last, tip = self.links[-1], self.tip_body
        R = np.array(self.tip_rotation)
        body = combine([(last, np.eye(3), np.zeros(3)), (tip, R, np.array(self.tip_xyz))])
        lumped = SpatialLink(body.mass, body.com, body.inertia, last.origin_xyz, last.origin_rpy, last.axis, last.origin_rotation)
        return self.links[:-1] + (lumped,)

    def as_array(self) -> np.ndarray:
        """The kernels' parameter array ``p`` (layout in derive/spatial.py), tip body lumped.

        Every joint axis is turned into the z axis of an aligned frame
        (:func:`~spacerobot.model.spatial_params.axis_alignment`); placements, first moments and inertias are
        expressed in the aligned frames; inertias are about the frame origin.
        """
        links = self.lumped_links()

        def body(b: SpatialBody, Ra: np.ndarray) -> list:
            c = Ra.T @ np.array(b.com)
            Ic = Ra.T @ inertia_matrix(b.inertia) @ Ra
            IO = Ic + b.mass * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axes, CoM -> frame origin
            return [b.mass, *(b.mass * c), *inertia_six(IO)]

        out = body(self.base, np.eye(3))
        Ra_prev = np.eye(3)
        aligned = []
        for link in links:
            Ra = axis_alignment(link.axis)
            R = Ra_prev.T @ np.array(link.origin_rotation) @ Ra
            out += [*R.ravel(), *(Ra_prev.T @ np.array(link.origin_xyz))]
            out += body(link, Ra)
            aligned.append(Ra)
            Ra_prev = Ra
        out += [*(Ra_prev.T @ np.array(self.tip_rotation)).ravel(), *(Ra_prev.T @ np.array(self.tip_xyz))]
        for Ra in aligned:
            out += list(Ra.T.ravel())
        return np.array(out, dtype=float)


def combine(parts) -> SpatialBody:
    """One rigid body equivalent to several fixed together (3-D parallel-axis rule).

    Parameters
    ----------
    parts : sequence of (SpatialBody, R, p)
        Each body with its frame's rotation ``R`` (3, 3) and origin ``p`` (3,)
        in the frame of the result.

    Returns
    -------
    SpatialBody
        ``m = sum m_k``, ``c = sum m_k c_k / m`` and
        ``I = sum R_k I_k R_k^T + m_k (|d_k|^2 1 - d_k d_k^T)``, ``d_k = c_k - c``.
    """
    masses = np.array([b.mass for b, _, _ in parts])
    coms = np.array([R @ np.array(b.com) + p for b, R, p in parts])
    m = float(masses.sum())
    c = masses @ coms / m
    I = np.zeros((3, 3))
    for (b, R, _), mk, ck in zip(parts, masses, coms):
        d = ck - c
        I += R @ inertia_matrix(b.inertia) @ R.T + mk * (d @ d * np.eye(3) - np.outer(d, d))
    return SpatialBody(m, tuple(c), inertia_six(I))
