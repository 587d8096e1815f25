"""A planar chain read from a URDF file (docs/guide/robots.md, "Chains of n links"; theory.md eq. (42) for the lumping).

Mapping:

- the root link (the one that is no joint's child) is the free-floating
  base: its inertial origin is the base CoM, ``mass`` is m0, ``izz`` is J0;
- each ``revolute`` or ``continuous`` joint with axis (0 0 +-1) is a joint of
  the chain; its origin x, measured in the parent link's frame, places joint
  i on link i-1 (``l_{i-1}``, for the base measured from its CoM);
- each moving link's inertial origin x is b_i, its ``izz`` J_i, ``mass`` m_i;
- ``fixed`` joints lump their child into the parent (mass, CoM, and the
  parallel-axis rule for izz);
- l_n, the last link's length, is the origin x of its tip: the one link
  hanging from it by fixed joints only with no further child (or the link
  named by ``tip_link``).

Joints and CoMs must lie on each link's x axis: an origin with a y or z
offset, a non-zero rpy, an axis other than (0 0 1), a prismatic or other joint
type, a branch, or a closed loop (a link with two parents, or links unreachable
from the root, named with the loop they hang from) does not fit the chain model and is a ``ValueError`` naming
the element.  An axis (0 0 -1) is refused rather than silently flipped: its
URDF angle would be -th_i, so every angle the tools report (``initial.q``, the
time series, the limits) would have the opposite sign to the URDF's.  Every
number attribute of an ``<inertial>``'s ``<mass>``, ``<inertia>`` (all six,
though the chain reads only ``izz``) and ``<origin>``, and of a joint's
``<origin>``, must be a finite number: anything else is a ``ValueError``
naming the link or joint and the attribute.

Each moving joint's ``<limit>`` gives the joint's ``joint_lower`` /
``joint_upper`` [rad] (``revolute`` only; a ``continuous`` joint has none),
``joint_velocity`` [rad/s] and ``joint_effort`` [N m]; an absent element or
attribute is no limit (URDF itself defaults ``lower``/``upper`` to 0, which
would lock the joint).  docs/theory.md §7 says how they are enforced.

Limits (docs/guide/reliability.md): a file over :data:`MAX_URDF_BYTES` or with
more than :data:`MAX_URDF_LINKS` links is refused before it is parsed or
walked; parsing and the walk take time linear in the file.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from .._validate import one_line, read_limited
from .params import RobotParams

MOVING = ("revolute", "continuous")
MAX_URDF_BYTES = 16 << 20
"""Largest URDF read [bytes] (16 MiB; a planar chain needs a few kB)."""
MAX_URDF_LINKS = 10_000
"""Most ``<link>`` elements in a URDF (each moving body may lump many fixed ones)."""


def read_root(path: Path) -> ET.Element:
    """The root element of a URDF file, within the limits (both loaders read through this).

    Raises
    ------
    ValueError
        ``PATH: larger than 16 MiB ...`` (:data:`MAX_URDF_BYTES`; the file is
        not read further, so an endless one is safe), ``PATH: no such file``,
        ``PATH: cannot read: ...``, ``PATH: cannot read as XML: ...``, or ``PATH: N links, over the limit ...``
        (:data:`MAX_URDF_LINKS`).
    """
    try:
        data = read_limited(path, MAX_URDF_BYTES, "a URDF file")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise ValueError(f"{path}: cannot read as XML: {exc}") from None
    n = sum(1 for _ in root.iterfind("link"))
    if n > MAX_URDF_LINKS:
        raise ValueError(f"{path}: {n} links, over the limit of {MAX_URDF_LINKS} links in a URDF")
    return root



@dataclass
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    x: float
    limits: tuple = (-math.inf, math.inf, math.inf, math.inf)
    """``(lower, upper, velocity, effort)`` of ``<limit>``; infinite where absent."""


def read_joints(path: Path, supported: str) -> tuple[dict[str, ET.Element], Iterator[tuple]]:
    """The links and joints of a serial-chain URDF, checked as both loaders need them.

    Parameters
    ----------
    path : Path
        The URDF (read within :func:`read_root`'s size and link-count limits).
    supported : str
        The joint types the caller's model takes, for the message naming one it does not.

    Returns
    -------
    links : dict
        ``<link>`` elements by name.
    joints : iterator of (element, name, type, where, parent, child)
        In document order, each checked as it is reached (so a caller's own
        check of an earlier joint is reported first); ``where`` is
        ``"joint 'NAME'"`` for messages.

    Raises
    ------
    ValueError
        The root is not ``<robot>``, a link is defined twice, a joint has another
        type, names a link that does not exist, or gives a link a second parent.
    """
    root = read_root(path)
    if root.tag != "robot":
        raise ValueError(f"{path}: the root element is <{root.tag}>, not <robot>")
    links = {}
    for link in root.findall("link"):
        if link.get("name") in links:
            raise ValueError(f"link '{link.get('name')}': defined twice")
        links[link.get("name")] = link

    def joints():
        parent_joint = {}
        for elem in root.findall("joint"):
            name, kind = elem.get("name"), elem.get("type")
            where = f"joint '{name}'"
            if kind not in MOVING + ("fixed",):
                raise ValueError(f"{where}: type '{kind}' is not supported (only {supported})")
            parent, child = elem.find("parent"), elem.find("child")
            parent = parent.get("link") if parent is not None else None
            child = child.get("link") if child is not None else None
            for role, link in (("parent", parent), ("child", child)):
                if link not in links:
                    raise ValueError(f"{where}: {role} link {link!r} is not defined")
            if child in parent_joint:
                raise ValueError(f"{where}: link '{child}' already has parent joint '{parent_joint[child]}' (a closed loop)")
            parent_joint[child] = name
            yield elem, name, kind, where, parent, child

    return links, joints()


def _limit(elem: ET.Element, kind: str, where: str) -> tuple:
    """``(lower, upper, velocity, effort)`` of a moving joint's ``<limit>`` (none where absent)."""
    limit = elem.find("limit")
    out = {"lower": -math.inf, "upper": math.inf, "velocity": math.inf, "effort": math.inf}
    if limit is None:
        return tuple(out.values())
    for attr in out:
        text = limit.get(attr)
        if text is None or (kind == "continuous" and attr in ("lower", "upper")):
            continue
        try:
            v = float(text)
        except ValueError:
            raise ValueError(f"{where}: <limit {attr}={text!r}> is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"{where}: <limit {attr}={text!r}> must be finite (leave it out for no limit)")
        if attr in ("velocity", "effort") and not v > 0:
            raise ValueError(f"{where}: <limit {attr}={text!r}> must be > 0 (leave it out for no limit)")
        out[attr] = v
    if not out["lower"] < out["upper"]:
        raise ValueError(f"{where}: <limit lower={out['lower']:g} upper={out['upper']:g}> needs lower < upper")
    return tuple(out.values())


@dataclass
class _Mass:
    """A rigid body in the plane: mass, CoM x along the body axis, izz about the CoM."""

    m: float
    x: float
    izz: float


def _floats(elem: ET.Element, attr: str, default: str, where: str) -> tuple[float, ...]:
    text = elem.get(attr, default) if elem is not None else default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise ValueError(f"{where}: {attr}={text!r} is not a list of numbers") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{where}: {attr}={text!r} needs 3 finite numbers")
    return values


INERTIAL_NUMBERS = (("mass", ("value",)), ("inertia", ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")))
"""The number attributes of an ``<inertial>``'s elements (its ``<origin>`` is read by ``_floats``)."""


def check_inertial_numbers(inertial: ET.Element, where: str) -> None:
    """Every number attribute of ``inertial``'s ``<mass>`` and ``<inertia>`` a finite number, used or not.

    A planar chain reads only ``izz``; a NaN in ``ixx`` would still say the
    file is broken, so it is refused as if it were read.

    Raises
    ------
    ValueError
        ``WHERE: <inertia ixx="nan"> must be a finite number``.
    """
    for tag, attrs in INERTIAL_NUMBERS:
        elem = inertial.find(tag)
        for attr in attrs if elem is not None else ():
            text = elem.get(attr)
            if text is None:
                continue
            try:
                ok = math.isfinite(float(text))
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(f'{where}: <{tag} {attr}="{one_line(text)}"> must be a finite number')


def check_reached(path, links, parent: dict, reached: set, root: str) -> None:
    """Every link reached from the root: else the links that are not, and the closed loop they hang from.

    Each link but the root has one parent (:func:`read_joints`), so going up
    from a link the walk did not reach never meets the root: it ends in a
    loop of joints, which is named in parent-to-child order.

    Parameters
    ----------
    path : Path
        The URDF (for the message).
    links : iterable of str
        Every link, in document order.
    parent : dict
        Child link name -> parent link name.
    reached, root
        The links the walk from ``root`` reached.

    Raises
    ------
    ValueError
        ``PATH: links 'a', 'b' are not reachable from the base 'bus': the joints of 'a', 'b' form a closed
        loop ('a' -> 'b' -> 'a')``.
    """
    order = {name: k for k, name in enumerate(links)}
    unreached = [name for name in links if name not in reached]
    if not unreached:
        return
    up, at, name = [], {}, unreached[0]
    while name not in at:
        at[name] = len(up)
        up.append(name)
        name = parent[name]
    loop = up[at[name]:][::-1]  # parent to child
    first = min(range(len(loop)), key=lambda k: order[loop[k]])
    loop = loop[first:] + loop[:first]  # from the loop's first link in the file

    def names(seq):
        return ", ".join(f"'{one_line(str(n))}'" for n in seq)

    what = f"link {names(unreached)} is" if len(unreached) == 1 else f"links {names(unreached)} are"
    raise ValueError(f"{path}: {what} not reachable from the base '{one_line(str(root))}': the joints of "
                     f"{names(loop)} form a closed loop ({' -> '.join(names([n]) for n in loop + loop[:1])})")


def _planar_origin(elem: ET.Element, where: str) -> float:
    """The x of an ``<origin>`` that must lie on the x axis with no rotation."""
    origin = elem.find("origin")
    x, y, z = _floats(origin, "xyz", "0 0 0", where)
    rpy = _floats(origin, "rpy", "0 0 0", where)
    if y != 0.0 or z != 0.0:
        raise ValueError(f"{where}: origin xyz ({x:g} {y:g} {z:g}) is off the link's x axis (y and z must be 0)")
    if any(rpy):
        raise ValueError(f"{where}: origin rpy ({' '.join(f'{v:g}' for v in rpy)}) is not zero")
    return x


def _inertial(link: ET.Element, name: str, required: bool) -> _Mass:
    where = f"link '{name}'"
    inertial = link.find("inertial")
    if inertial is None:
        if required:
            raise ValueError(f"{where}: no <inertial> (a base or moving link needs mass and izz)")
        return _Mass(0.0, 0.0, 0.0)
    check_inertial_numbers(inertial, where)
    x = _planar_origin(inertial, f"{where} <inertial>")
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is None or mass.get("value") is None:
        raise ValueError(f"{where}: <inertial> has no <mass value=...>")
    if inertia is None or inertia.get("izz") is None:
        raise ValueError(f"{where}: <inertial> has no <inertia izz=...>")
    try:
        m, izz = float(mass.get("value")), float(inertia.get("izz"))
    except ValueError:
        raise ValueError(f"{where}: mass and izz must be numbers") from None
    if not (math.isfinite(m) and m > 0):
        raise ValueError(f"{where}: <mass value> must be > 0, got {m!r}")
    if not (math.isfinite(izz) and izz >= 0):
        raise ValueError(f"{where}: <inertia izz> must be >= 0, got {izz!r}")
    return _Mass(m, x, izz)


def _lump(parts: list[_Mass]) -> _Mass:
    """One body equivalent to ``parts`` (parallel-axis rule, as for the tip body in theory.md §1)."""
    m = math.fsum(p.m for p in parts)
    if m <= 0:
        return _Mass(m, 0.0, math.fsum(p.izz for p in parts))
    x = math.fsum(p.m * p.x for p in parts) / m
    return _Mass(m, x, math.fsum(p.izz + p.m * (p.x - x) ** 2 for p in parts))


def load_planar_urdf(path, tip_link: str | None = None) -> RobotParams:
    """Read a planar free-floating chain from a URDF file.

    Parameters
    ----------
    path : str or Path
        The URDF file.
    tip_link : str, optional
        The link whose frame origin is the tip E of the last moving link;
        default the only link below it reached by fixed joints alone and
        having no child.

    Returns
    -------
    RobotParams
        ``lengths``, ``com_offsets``, ``masses`` and ``inertias`` of the chain,
        fixed-joint children lumped into their moving link (no tip body), and
        the joints' ``<limit>`` as ``joint_lower``, ``joint_upper``,
        ``joint_velocity`` and ``joint_effort`` (infinite where absent).

    Raises
    ------
    ValueError
        Naming the URDF element that does not fit the chain model (see the
        module docstring), or the file if it is not a URDF.

    References
    ----------
    docs/guide/robots.md, "Chains of n links"; theory.md eq. (42) for the lumping.
    """
    path = Path(path)
    links, elements = read_joints(path, "revolute/continuous about z, and fixed")
    joints, parent_of = [], {}
    for elem, name, kind, where, parent, child in elements:
        limits = _Joint.limits
        if kind in MOVING:
            axis = _floats(elem.find("axis"), "xyz", "1 0 0", where)
            if axis[0] != 0.0 or axis[1] != 0.0 or abs(axis[2]) != 1.0:
                raise ValueError(f"{where}: axis ({' '.join(f'{v:g}' for v in axis)}) is not along z")
            if axis[2] != 1.0:
                raise ValueError(
                    f"{where}: axis (0 0 -1) is refused: spacerobot measures every joint angle about +z, so this "
                    "joint's angles would have the opposite sign to the URDF's; write axis (0 0 1) and negate the "
                    "joint's angles (lower/upper become -upper/-lower)"
                )
            limits = _limit(elem, kind, where)
        joint = _Joint(name, kind, parent, child, _planar_origin(elem, where), limits)
        joints.append(joint)
        parent_of[child] = joint
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise ValueError(f"{path}: needs one root link (the base), found {roots or 'none (a cycle)'}")
    children = {name: [] for name in links}
    for j in joints:  # one pass, in document order (the order the branch check reports)
        children[j.parent].append(j)

    # Walk from the base: every link belongs to a moving body (the base or the
    # child of a revolute joint) at offset x along that body's axis.
    bodies = [[]]  # per moving body: (link name, offset x)
    revolute = [None]  # per moving body: (joint, its offset x in the body)
    stack = [(roots[0], 0, 0.0)]
    while stack:
        name, body, x = stack.pop()
        bodies[body].append((name, x))
        for j in children[name]:  # document order: the second revolute joint is the branch
            if j.kind == "fixed":
                stack.append((j.child, body, x + j.x))
                continue
            if revolute[body] is not None:
                raise ValueError(
                    f"joint '{j.name}': a branch; link '{bodies[body][0][0]}' already continues the chain "
                    f"through joint '{revolute[body][0].name}'"
                )
            revolute[body] = (j, x + j.x)
            bodies.append([])
            revolute.append(None)
            stack.append((j.child, len(bodies) - 1, 0.0))
    check_reached(path, links, {child: j.parent for child, j in parent_of.items()},
                  {name for body in bodies for name, _ in body}, roots[0])
    n = len(bodies) - 1
    if n < 1:
        raise ValueError(f"{path}: no revolute joint about z below the root link '{roots[0]}'")

    lumped = []
    for body in bodies:
        head = body[0][0]
        parts = []
        for name, x in body:
            part = _inertial(links[name], name, required=name == head)
            parts.append(_Mass(part.m, part.x + x, part.izz))
        lumped.append(_lump(parts))
    last = bodies[-1]
    if tip_link is None:
        leaves = [(name, x) for name, x in last[1:] if not children[name]]
        if len(leaves) != 1:
            found = ", ".join(f"'{name}'" for name, _ in leaves) or "none"
            raise ValueError(
                f"link '{last[0][0]}': the tip of the last link must be one fixed child link without children "
                f"(found {found}); pass tip_link"
            )
        tip_x = leaves[0][1]
    else:
        tips = [x for name, x in last if name == tip_link]
        if not tips:
            raise ValueError(f"link '{tip_link}': not on the last link '{last[0][0]}' (tip_link)")
        tip_x = tips[0]
    lengths = [revolute[0][1] - lumped[0].x] + [revolute[i][1] for i in range(1, n)] + [tip_x]
    lower, upper, velocity, effort = zip(*(revolute[i][0].limits for i in range(n)))
    try:
        return RobotParams(
            lengths=tuple(lengths),
            com_offsets=tuple(b.x for b in lumped[1:]),
            masses=tuple(b.m for b in lumped),
            inertias=tuple(b.izz for b in lumped),
            joint_lower=lower, joint_upper=upper, joint_velocity=velocity, joint_effort=effort,
        )
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def load_urdf(path, tip_link: str | None = None, spatial: bool | None = None):
    """Read a free-floating chain from a URDF file: planar parameters for a planar chain, spatial otherwise.

    Parameters
    ----------
    path : str or Path
    tip_link : str, optional
        The end-effector link (see :func:`load_planar_urdf` and
        :func:`spacerobot.model.spatial_urdf.load_spatial_urdf`).
    spatial : bool, optional
        ``True`` forces the spatial model, ``False`` the planar one; by
        default a chain the planar model can hold (every axis along z, every
        offset on the link's x axis, no rpy) is planar and any other chain
        spatial.

    Returns
    -------
    RobotParams or spacerobot.model.SpatialParams

    Raises
    ------
    ValueError
        Naming the URDF element that fits neither model (the spatial loader's
        message; the planar one's with ``spatial=False``).
    """
    from .spatial_urdf import load_spatial_urdf

    if spatial is False:
        return load_planar_urdf(path, tip_link)
    if not spatial:
        try:
            return load_planar_urdf(path, tip_link)
        except ValueError:
            pass  # not a planar chain: the spatial loader accepts it or names what fits neither
    return load_spatial_urdf(path, tip_link)
