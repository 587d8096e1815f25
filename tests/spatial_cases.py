"""Random spatial robots written as URDF files, and random states (shared by the spatial tests)."""
from __future__ import annotations


import numpy as np


from spacerobot.testing.spatial_peers import (  # noqa: E402,F401
    random_inertia,
    random_spatial_urdf as random_urdf,
)


def random_state(rng, n: int, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``q = [r0, quat (x, y, z, w), th]`` (random unit quaternion) and ``v = [v_b, w_b, dth]``."""
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    q = np.r_[rng.uniform(-2, 2, 3), quat, rng.uniform(-np.pi, np.pi, n)]
    v = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(-2, 2, n)] * speed
    return q, v


def rel_err(a, b) -> float:
    """max |a - b| / max |b|."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def planar_to_spatial(qp, qdp, com0=(0.0, 0.0, 0.0)):
    """A planar state ``[x0, y0, th0, th..]`` (base CoM, theory.md §1.1) as spatial ``(q, v)`` (theory.md eq. (82)).

    ``com0`` is the base CoM in the spatial base frame: ``r0 = r_C0 - R com0``,
    ``v_b = R^T (dr_C0/dt - w x R com0)``, ``w_b = (0, 0, dth0)``.
    """
    qp, qdp = np.asarray(qp, float), np.asarray(qdp, float)
    c, s = np.cos(qp[2] / 2), np.sin(qp[2] / 2)
    R = np.array([[np.cos(qp[2]), -np.sin(qp[2]), 0], [np.sin(qp[2]), np.cos(qp[2]), 0], [0, 0, 1]])
    Rc = R @ np.asarray(com0, float)
    w = np.array([0.0, 0.0, qdp[2]])
    r0 = np.r_[qp[:2], 0.0] - Rc
    vb = R.T @ (np.r_[qdp[:2], 0.0] - np.cross(w, Rc))
    return np.r_[r0, 0.0, 0.0, s, c, qp[3:]], np.r_[vb, w, qdp[3:]]


def spatial_to_planar(q, v, com0=(0.0, 0.0, 0.0)):
    """Inverse of :func:`planar_to_spatial` for a planar spatial state (z, roll, pitch zero)."""
    th0 = 2 * np.arctan2(q[5], q[6])
    R = np.array([[np.cos(th0), -np.sin(th0), 0], [np.sin(th0), np.cos(th0), 0], [0, 0, 1]])
    Rc = R @ np.asarray(com0, float)
    rc = q[:3] + Rc
    vc = R @ v[:3] + np.cross(R @ v[3:6], Rc)
    return np.r_[rc[:2], th0, q[7:]], np.r_[vc[:2], v[5], v[6:]]


def planar_params_as_spatial(params):
    """A planar chain (RobotParams) as a spatial one that stays planar (theory.md §10.10).

    Every axis along z, joint i at ``l_{i-1}`` and CoM i at ``b_i`` on the link's x
    axis, inertias ``J_i`` about every axis (aligned with z), the base frame at the
    base CoM, the end effector at ``l_n`` on link n's x axis (a tip body already
    lumped into ``params.as_array()`` is not used: pass params without one).
    """
    from spacerobot.model import SpatialBody, SpatialLink, SpatialParams

    l, b, m, J = params.lengths, params.com_offsets, params.masses, params.inertias
    links = []
    for i in range(1, params.n_links + 1):
        links.append(SpatialLink(m[i], (b[i - 1], 0, 0), (J[i], 0, 0, J[i], 0, J[i]), origin_xyz=(l[i - 1], 0, 0),
                                 axis=(0, 0, 1)))
    return SpatialParams(SpatialBody(m[0], (0, 0, 0), (J[0], 0, 0, J[0], 0, J[0])), tuple(links), tip_xyz=(l[-1], 0, 0))
