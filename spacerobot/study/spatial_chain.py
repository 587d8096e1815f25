"""A spatial robot as the config writes it: flat per-quantity vectors (docs/theory.md §10.4, §10.5).

``[robot] spatial = true`` (or a URDF that is not planar) makes ``[robot]`` a
spatial chain of a free-flying base and n revolute joints.  Its keys are one
vector per quantity, bodies in order base, link 1, ..., link n:

- ``masses``: m0..mn [kg] (n from its length);
- ``coms``: each body's CoM in its own frame, 3 values per body [m];
- ``inertias``: each body's inertia about its CoM, 6 values per body in the
  order of :data:`~spacerobot.model.spatial_params.INERTIA_KEYS`
  (ixx, ixy, ixz, iyy, iyz, izz) [kg m^2];
- ``joint_xyz``, ``joint_rpy``: joint i's origin in link i-1's frame (URDF
  ``<origin xyz rpy>``), 3 values per joint [m, rad];
- ``joint_axes``: joint i's axis in link i's frame, 3 values per joint;
- ``tip_xyz``, ``tip_rpy``: the end-effector frame in link n's frame.

Flat vectors are what sweeps and Monte Carlo draws address: ``robot.inertias``
sampled with a relative spread perturbs every element on its own.
:meth:`~spacerobot.study.spatial_chain.SpatialChain.from_params` writes a :class:`~spacerobot.model.spatial_params.SpatialParams` (a URDF's
chain) in this form; the URDF's fixed-joint rotations become rpy angles
(:func:`matrix_rpy`), and the case is built from those numbers, so a case read
from a URDF and its ``config.resolved.toml`` run bit for bit alike.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import check_vector, show
from ..model.params import LIMIT_FIELDS
from ..model.spatial_params import INERTIA_KEYS, SpatialBody, SpatialLink, SpatialParams, triangle_violation

SPATIAL_KEYS = ("masses", "coms", "inertias", "joint_xyz", "joint_rpy", "joint_axes", "tip_xyz", "tip_rpy")
"""The ``[robot]`` keys of a spatial chain (besides ``spatial = true``), in resolved order."""
PER_BODY = {"masses": 1, "coms": 3, "inertias": 6}
"""Values per body (base and links) of the per-body keys."""
PER_JOINT = {"joint_xyz": 3, "joint_rpy": 3, "joint_axes": 3}
"""Values per joint of the per-joint keys."""


def matrix_rpy(R) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation, the inverse of :func:`~spacerobot.model.spatial_params.rpy_matrix`.

    ``R = Rz(yaw) Ry(pitch) Rx(roll)`` with pitch in [-pi/2, pi/2]; at
    ``|pitch| = pi/2`` (gimbal lock) roll is 0 and yaw carries the rest.

    Parameters
    ----------
    R : array_like, shape (3, 3)
        A rotation matrix.

    Returns
    -------
    (roll, pitch, yaw) : tuple of float, [rad]
    """
    R = np.asarray(R, float)
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[2, 1], R[2, 2]) < 1e-12:  # cos(pitch) = 0: only yaw - roll (or yaw + roll) is defined
        return 0.0, pitch + 0.0, math.atan2(-R[0, 1], R[1, 1]) + 0.0
    return math.atan2(R[2, 1], R[2, 2]) + 0.0, pitch + 0.0, math.atan2(R[1, 0], R[0, 0]) + 0.0  # no -0.0


def _body_name(i: int) -> str:
    return "the base" if i == 0 else f"link {i}"


@dataclass(frozen=True)
class SpatialChain:
    """The ``[robot]`` (or ``[model]``) table of a spatial robot; checked, with its :class:`~spacerobot.model.spatial_params.SpatialParams`.

    Parameters
    ----------
    masses : sequence of n + 1 float, [kg]
        m0 (base), m1..mn; required; n = 1..7 from its length.
    coms : sequence of 3 (n + 1) float, [m]
        CoM of each body in its own frame; default all zero.
    inertias : sequence of 6 (n + 1) float, [kg m^2]
        Each body's ``(ixx, ixy, ixz, iyy, iyz, izz)`` about its CoM; required,
        each positive definite.
    joint_xyz : sequence of 3 n float, [m]
        Joint i's origin in link i-1's frame (the base frame for joint 1); required.
    joint_rpy : sequence of 3 n float, [rad]
        Its orientation (URDF roll-pitch-yaw); default all zero.
    joint_axes : sequence of 3 n float
        Joint i's axis in link i's frame, each non-zero (normalised); required.
    tip_xyz, tip_rpy : sequence of 3 float, [m, rad]
        The end-effector frame in link n's frame; default link n's origin.
    joint_lower, joint_upper, joint_velocity, joint_effort : sequence of n float, optional
        The joint limits [rad, rad, rad/s, N m], as a planar robot's (the same
        keys, checks and messages, :data:`~spacerobot.model.params.LIMIT_FIELDS`);
        a URDF's ``<limit>`` gives them; default none (``-inf`` / ``inf``).
    spatial : bool
        Always true (the key that selects this form).

    Attributes
    ----------
    params : SpatialParams
        The chain these numbers describe (``Robot(chain.params)`` is its :class:`~spacerobot.model.spatial_robot.SpatialRobot`).

    Raises
    ------
    ValueError
        ``KEY...: ...`` naming the key, the body or joint and its values.
    """

    masses: tuple | None = None
    coms: tuple | None = None
    inertias: tuple | None = None
    joint_xyz: tuple | None = None
    joint_rpy: tuple | None = None
    joint_axes: tuple | None = None
    tip_xyz: tuple = (0.0, 0.0, 0.0)
    tip_rpy: tuple = (0.0, 0.0, 0.0)
    joint_lower: tuple | None = None
    joint_upper: tuple | None = None
    joint_velocity: tuple | None = None
    joint_effort: tuple | None = None
    spatial: bool = True
    params: SpatialParams = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.spatial is not True:
            raise ValueError(f"spatial: a spatial chain has spatial = true, got {show(self.spatial)}")
        if self.masses is None:
            raise ValueError("masses: a spatial robot needs masses = [m0 (base), m1, ..., mn] (n joints from its length)")
        masses = check_vector(self.masses, None, "masses")
        n = masses.size - 1
        if n < 1:
            raise ValueError(f"masses: expected m0 (base) and at least one link mass, got {masses.size} value(s)")
        from ..model.spatial_robot import kernels_for

        try:
            kernels_for(n)
        except ValueError as exc:
            raise ValueError(f"masses: {exc}") from None
        sizes = {k: per * (n + 1) for k, per in PER_BODY.items()} | {k: per * n for k, per in PER_JOINT.items()}
        sizes |= {"tip_xyz": 3, "tip_rpy": 3}
        zero_default = ("coms", "joint_rpy")
        values = {}
        for k in SPATIAL_KEYS:
            v = getattr(self, k)
            if v is None and k in zero_default:
                v = (0.0,) * sizes[k]
            if v is None:
                what = {"inertias": "6 values per body (ixx, ixy, ixz, iyy, iyz, izz), base first",
                        "joint_xyz": "3 values per joint (the joint origin in the parent link's frame)",
                        "joint_axes": "3 values per joint (its axis in its link's frame)"}[k]
                raise ValueError(f"{k}: a spatial robot of {n} joint{'s' if n > 1 else ''} (from masses) needs "
                                 f"{sizes[k]} values, {what}; it is not set")
            arr = check_vector(v, None, k)
            if arr.size != sizes[k]:
                per = PER_BODY.get(k) or PER_JOINT.get(k)
                how = f"{per} per {'body, base first' if k in PER_BODY else 'joint'}, " if per else ""
                raise ValueError(f"{k}: the robot has {n} joint{'s' if n > 1 else ''} (from masses), so {k} needs "
                                 f"{sizes[k]} values ({how}got {arr.size})")
            values[k] = tuple(float(x) for x in arr)
            object.__setattr__(self, k, values[k])
        bodies = []
        for i in range(n + 1):
            m, com, six = values["masses"][i], values["coms"][3 * i:3 * i + 3], values["inertias"][6 * i:6 * i + 6]
            if not m > 0:
                raise ValueError(f"masses[{i}]: the mass of {_body_name(i)} must be > 0 kg, got {show(m)}")
            eig = np.linalg.eigvalsh(np.array([[six[0], six[1], six[2]], [six[1], six[3], six[4]], [six[2], six[4], six[5]]]))
            if not eig[0] > 0:
                raise ValueError(
                    f"inertias[{6 * i}:{6 * i + 6}]: the inertia of {_body_name(i)} ({', '.join(INERTIA_KEYS)} = "
                    f"{show(list(six))}) is not positive definite (eigenvalues {', '.join(f'{e:.6g}' for e in eig)})")
            why = triangle_violation(six)
            if why is not None:
                raise ValueError(f"inertias[{6 * i}:{6 * i + 6}]: the inertia of {_body_name(i)}: {why}")
            bodies.append((m, com, six))
        links = []
        for j in range(n):
            axis = values["joint_axes"][3 * j:3 * j + 3]
            if not float(np.linalg.norm(axis)) > 1e-9:
                raise ValueError(f"joint_axes[{3 * j}:{3 * j + 3}]: the axis of joint {j + 1} must not be zero, got {show(list(axis))}")
            m, com, six = bodies[j + 1]
            links.append(SpatialLink(m, com, six, origin_xyz=values["joint_xyz"][3 * j:3 * j + 3],
                                     origin_rpy=values["joint_rpy"][3 * j:3 * j + 3], axis=axis))
        m, com, six = bodies[0]
        params = SpatialParams(SpatialBody(m, com, six), tuple(links), tip_xyz=values["tip_xyz"], tip_rpy=values["tip_rpy"],
                               **{k: getattr(self, k) for k in LIMIT_FIELDS})
        object.__setattr__(self, "params", params)
        for k in LIMIT_FIELDS:  # n floats each, as RobotParams holds them
            object.__setattr__(self, k, getattr(params, k))

    @classmethod
    def from_params(cls, params: SpatialParams) -> "SpatialChain":
        """The config form of a chain (e.g. a URDF's), its tip body lumped into link n.

        Joint and tip rotations are written as URDF rpy angles (:func:`matrix_rpy`),
        which reproduce the matrices to rounding (~1e-16).
        """
        links = params.lumped_links()
        bodies = (params.base, *links)
        return cls(
            masses=tuple(b.mass for b in bodies),
            coms=tuple(x for b in bodies for x in b.com),
            inertias=tuple(x for b in bodies for x in b.inertia),
            joint_xyz=tuple(x for l in links for x in l.origin_xyz),
            joint_rpy=tuple(x for l in links for x in matrix_rpy(l.origin_rotation)),
            joint_axes=tuple(x for l in links for x in l.axis),
            tip_xyz=params.tip_xyz,
            tip_rpy=matrix_rpy(params.tip_rotation),
            **{k: getattr(params, k) for k in LIMIT_FIELDS},
        )

    # the attributes the study reads of any robot (RobotParams has the same)
    @property
    def n_links(self) -> int:
        """n, the number of joints (and moving links)."""
        return self.params.n_links

    @property
    def has_motion_limits(self) -> bool:
        """Some joint has a finite angle or rate limit (:attr:`~spacerobot.model.spatial_params.SpatialParams.has_motion_limits`)."""
        return self.params.has_motion_limits

    def as_array(self) -> np.ndarray:
        """The spatial kernels' parameter array (:meth:`~spacerobot.model.spatial_params.SpatialParams.as_array`)."""
        return self.params.as_array()

    def named_values(self) -> dict[str, float]:
        """Every config number by name: ``masses[0]``, ``inertias[6]``, ... (for the model-vs-plant report)."""
        return {f"{k}[{i}]": v for k in SPATIAL_KEYS for i, v in enumerate(getattr(self, k))}


def relative_difference(model: SpatialChain, plant: SpatialChain) -> dict[str, float | None]:
    """``(model - plant) / plant`` per config number (``masses[0]``, ...); ``None`` where the plant's is 0 and the model's not.

    The spatial form of :func:`spacerobot.model.params.relative_difference`.

    Raises
    ------
    ValueError
        The chains have different numbers of joints.
    """
    if model.n_links != plant.n_links:
        raise ValueError(f"model: {model.n_links} joints, the plant has {plant.n_links}")
    out = {}
    for (name, m), p in zip(model.named_values().items(), plant.named_values().values()):
        out[name] = float((m - p) / p) if p != 0.0 else (0.0 if m == p else None)
    return out
