"""A spatial free-floating chain read from a URDF file (docs/theory.md §10.5).

Mapping:

- the root link (no joint's child) is the free-floating base; its frame is
  the base frame of ``q`` and ``nu``;
- each ``revolute`` or ``continuous`` joint, with any ``<origin xyz rpy>``
  and any unit ``<axis>``, is a joint of the chain, and its child link starts
  a moving body;
- ``fixed`` joints lump their child links into the moving body above them as
  spatial inertias (mass, CoM and the 3-D parallel-axis rule,
  :func:`spacerobot.model.spatial_params.combine`), a massive link on a fixed
  joint below the last moving link included: its mass is kept;
- the end effector is the frame of the one link hanging from the last moving
  link by fixed joints with no child (or ``tip_link``), else the last moving
  link's own frame.

A prismatic, floating or planar joint, a branch (two moving joints below one
body), a closed loop (a link with two parents, or links unreachable from the
root), a base or moving link without ``<inertial>``, or an inertia tensor that
is not positive definite or whose principal moments break the triangle
inequality does not fit the model and is a ``ValueError``
naming the element; so is a malformed ``<limit>`` (checked as by
:mod:`spacerobot.model.urdf`).

Each moving joint's ``<limit>`` gives ``joint_lower`` / ``joint_upper`` [rad]
(``revolute`` only; a ``continuous`` joint has none), ``joint_velocity``
[rad/s] and ``joint_effort`` [N m], exactly as the planar loader reads them;
an absent element or attribute is no limit.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .urdf import MOVING, _floats, _limit, check_inertial_numbers, check_reached, read_joints
from .spatial_params import (INERTIA_KEYS, SpatialBody, SpatialLink, SpatialParams, combine, rpy_matrix,
                             triangle_violation)


def _origin(elem, where: str) -> tuple[np.ndarray, np.ndarray]:
    """``(R, p)`` of an element's ``<origin>`` (identity if absent)."""
    origin = elem.find("origin")
    return rpy_matrix(_floats(origin, "rpy", "0 0 0", where)), np.array(_floats(origin, "xyz", "0 0 0", where))


def _inertial(link, name: str, required: bool) -> SpatialBody | None:
    """The link's ``<inertial>`` as a body in the link frame (None if absent and not required)."""
    where = f"link '{name}'"
    inertial = link.find("inertial")
    if inertial is None:
        if required:
            raise ValueError(f"{where}: no <inertial> (the base and every moving link need mass and inertia)")
        return None
    check_inertial_numbers(inertial, where)
    R, p = _origin(inertial, f"{where} <inertial>")
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is None or mass.get("value") is None:
        raise ValueError(f"{where}: <inertial> has no <mass value=...>")
    for key in INERTIA_KEYS:
        if inertia is None or inertia.get(key) is None:
            raise ValueError(f"{where}: <inertial> has no <inertia {key}=...>")
    try:
        m = float(mass.get("value"))
        six = [float(inertia.get(k)) for k in INERTIA_KEYS]
    except ValueError:
        raise ValueError(f"{where}: mass and inertia values must be numbers") from None
    if not (math.isfinite(m) and m > 0):
        raise ValueError(f"{where}: <mass value> must be > 0, got {m!r}")
    if not all(math.isfinite(v) for v in six):
        raise ValueError(f"{where}: <inertia> values must be finite")
    I = np.array([[six[0], six[1], six[2]], [six[1], six[3], six[4]], [six[2], six[4], six[5]]])
    eig = np.linalg.eigvalsh(I)
    if not eig[0] > 0:
        raise ValueError(f"{where}: <inertia> is not positive definite (eigenvalues {', '.join(f'{e:.6g}' for e in eig)})")
    why = triangle_violation(six)
    if why is not None:
        raise ValueError(f"{where}: <inertia> {why}")
    I = R @ I @ R.T
    return SpatialBody(m, tuple(p), (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]))


def load_spatial_urdf(path, tip_link: str | None = None) -> SpatialParams:
    """Read a spatial free-floating chain from a URDF file.

    Parameters
    ----------
    path : str or Path
    tip_link : str, optional
        The link whose frame is the end effector; default the one link below
        the last moving link reached by fixed joints alone with no child, or
        the last moving link itself if it has no fixed child.

    Returns
    -------
    SpatialParams
        Fixed-joint children lumped into their moving link; the end-effector
        frame as ``tip_xyz``/``tip_rotation`` (no separate tip body: its mass is in
        link n).

    Raises
    ------
    ValueError
        Naming the element that does not fit (module docstring), or the file.
    """
    path = Path(path)
    links, elements = read_joints(path, "revolute, continuous and fixed")  # the planar loader's scan and limits
    joints, parent_of, children = [], {}, {name: [] for name in links}
    for elem, name, kind, where, parent, child in elements:
        R, p = _origin(elem, where)
        axis, limits = None, None
        if kind in MOVING:
            limits = _limit(elem, kind, where)  # (lower, upper, velocity, effort), as the planar loader reads them
            axis = np.array(_floats(elem.find("axis"), "xyz", "1 0 0", where))
            if not np.linalg.norm(axis) > 1e-9:
                raise ValueError(f"{where}: axis (0 0 0) is not a direction")
        joint = (name, kind, parent, child, R, p, axis, limits)
        joints.append(joint)
        parent_of[child] = joint
        children[parent].append(joint)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise ValueError(f"{path}: needs one root link (the base), found {roots or 'none (a closed loop)'}")

    # Walk from the base: every link belongs to a moving body at pose (R, p) in that body's frame.
    bodies = [[]]  # per moving body: [(link name, R, p)]
    moving = [None]  # per body: (joint, R, p of the joint origin in the body frame)
    stack = [(roots[0], 0, np.eye(3), np.zeros(3))]
    seen = set()
    while stack:
        name, body, R, p = stack.pop()
        seen.add(name)
        bodies[body].append((name, R, p))
        for j in reversed(children[name]):
            jname, kind, _, child, Rj, pj, axis, _ = j
            Rc, pc = R @ Rj, p + R @ pj
            if kind == "fixed":
                stack.append((child, body, Rc, pc))
                continue
            if moving[body] is not None:
                raise ValueError(
                    f"joint '{jname}': a branch; link '{bodies[body][0][0]}' already continues the chain "
                    f"through joint '{moving[body][0][0]}'"
                )
            moving[body] = (j, Rc, pc)
            bodies.append([])
            moving.append(None)
            stack.append((child, len(bodies) - 1, np.eye(3), np.zeros(3)))
    check_reached(path, links, {child: j[2] for child, j in parent_of.items()}, seen, roots[0])
    n = len(bodies) - 1
    if n < 1:
        raise ValueError(f"{path}: no revolute joint below the root link '{roots[0]}'")

    lumped = []
    for body in bodies:
        parts = []
        for name, R, p in body:
            part = _inertial(links[name], name, required=name == body[0][0])
            if part is not None:
                parts.append((part, R, p))
        lumped.append(combine(parts))
    last = bodies[-1]
    if tip_link is None:
        leaves = [(name, R, p) for name, R, p in last[1:] if not children[name]]
        if len(leaves) > 1:
            found = ", ".join(f"'{name}'" for name, _, _ in leaves)
            raise ValueError(f"link '{last[0][0]}': the end effector must be one fixed child link without children (found {found}); pass tip_link")
        tip = leaves[0] if leaves else last[0]
    else:
        tips = [t for t in last if t[0] == tip_link]
        if not tips:
            raise ValueError(f"link '{tip_link}': not on the last moving link '{last[0][0]}' (tip_link)")
        tip = tips[0]
    _, R_tip, p_tip = tip
    links_out, limits = [], []
    for i in range(1, n + 1):
        (jname, _, _, _, _, _, axis, limit), Rj, pj = moving[i - 1]
        b = lumped[i]
        links_out.append(SpatialLink(b.mass, b.com, b.inertia, origin_xyz=tuple(pj), axis=tuple(axis), origin_rotation=Rj))
        limits.append(limit)
    lower, upper, velocity, effort = zip(*limits)
    return SpatialParams(lumped[0], tuple(links_out), tip_xyz=tuple(p_tip), tip_rotation=R_tip,
                         joint_lower=lower, joint_upper=upper, joint_velocity=velocity, joint_effort=effort)

