"""Random spatial robots written as URDF files, and random states (shared by the spatial tests)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _f(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def random_inertia(rng, mass, size=0.3) -> np.ndarray:
    """A physical inertia about the CoM (a box of random sides, turned by a random rotation), shape (6,)."""
    a, b, c = rng.uniform(0.3, 1.0, 3) * size
    principal = mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ np.diag(principal) @ Q.T
    return np.array([I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]])


def _inertial(rng, mass, size, rpy=True) -> str:
    I = random_inertia(rng, mass, size)
    origin = f'<origin xyz="{_f(rng.uniform(-0.2, 0.2, 3) * size / 0.3)}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3) if rpy else (0, 0, 0))}"/>'
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    attrs = " ".join(f'{k}="{float(v)!r}"' for k, v in zip(keys, I))
    return f'<inertial>{origin}<mass value="{float(mass)!r}"/><inertia {attrs}/></inertial>'


def random_urdf(path: Path, n: int, seed: int, fixed_mid: bool = True, tip_mass: float = 25.0) -> Path:
    """An n-joint chain with random axes, origins (xyz, rpy), full inertias; fixed-joint bodies.

    Link 1 (for n >= 2) carries a massive body on a fixed joint (an instrument
    box, lumped into link 1), and the last link carries a ``tip_mass`` kg body on
    a fixed joint: the end effector and a massive link on a fixed joint at the
    tip.
    """
    rng = np.random.default_rng(seed)
    parts = ['<?xml version="1.0"?>', f'<robot name="random{n}_{seed}">']
    parts.append(f'<link name="base">{_inertial(rng, rng.uniform(300, 1500), 1.5)}</link>')
    parent = "base"
    for i in range(1, n + 1):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        parts.append(f'<link name="link{i}">{_inertial(rng, rng.uniform(2, 30), 0.6)}</link>')
        parts.append(
            f'<joint name="j{i}" type="{"revolute" if i % 2 else "continuous"}"><parent link="{parent}"/><child link="link{i}"/>'
            f'<origin xyz="{_f(rng.uniform(-0.6, 0.6, 3))}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3))}"/>'
            f'<axis xyz="{_f(axis)}"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>'
        )
        if fixed_mid and i == 1 and n >= 2:
            parts.append(f'<link name="box1">{_inertial(rng, 12.0, 0.4)}</link>')
            parts.append(
                f'<joint name="box1_fix" type="fixed"><parent link="link1"/><child link="box1"/>'
                f'<origin xyz="{_f(rng.uniform(-0.3, 0.3, 3))}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3))}"/></joint>'
            )
        parent = f"link{i}"
    parts.append(f'<link name="tip">{_inertial(rng, tip_mass, 0.3)}</link>')
    parts.append(
        f'<joint name="tip_fix" type="fixed"><parent link="{parent}"/><child link="tip"/>'
        f'<origin xyz="{_f(rng.uniform(-0.5, 0.5, 3))}" rpy="{_f(rng.uniform(-np.pi, np.pi, 3))}"/></joint>'
    )
    parts.append("</robot>")
    path = Path(path)
    path.write_text("\n".join(parts) + "\n")
    return path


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
    """A planar state ``[x0, y0, th0, th..]`` (base CoM, paper.md §1) as spatial ``(q, v)`` (beyond.md §B6).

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
